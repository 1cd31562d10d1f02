# kubectl apply -k deploy/k8s   (after creating the two Secrets: see deploy/README.md)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/name: sparseplan
    includeSelectors: false
resources:
  - deployment.yaml
  - service.yaml
  - pdb.yaml
  - hpa.yaml
configMapGenerator:
  - name: sparseplan-config
    files:
      - server.json=../config/server.json
