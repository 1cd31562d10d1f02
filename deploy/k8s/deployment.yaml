# sparseplan-server replicas. Each pod uses all the cores it is given (one compute pool, one batcher);
# scale out with replicas, not with threads. Sessions are resumable on any replica, so a pod may drain
# or die without a robot losing its plan (the client reopens its Stream and resends goal + history).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sparseplan
spec:
  replicas: 2
  selector:
    matchLabels:
      app: sparseplan
  strategy:
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app: sparseplan
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      # Above --drain-delay-s (5) + --drain-grace-s (15) of server.json, so SIGKILL never cuts a drain short.
      terminationGracePeriodSeconds: 30
      # The "restricted" Pod Security Standard: non-root, no privilege escalation, all capabilities
      # dropped, and the container runtime's default seccomp profile.
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: server
          image: sparseplan:latest
          imagePullPolicy: IfNotPresent
          # The image's entrypoint reads /etc/sparseplan/server.json (the ConfigMap below replaces it);
          # these flags win over it.
          args:
            # Compute threads = the CPU request: the server would otherwise size its pool by the node's
            # cores, which a container's CPU quota does not change.
            - --threads=2
            - --tls-cert=/etc/sparseplan/tls/tls.crt
            - --tls-key=/etc/sparseplan/tls/tls.key
            - --api-key-file=/etc/sparseplan/keys/api-keys
            - --admin-key-file=/etc/sparseplan/keys/admin-keys
          ports:
            - name: grpc
              containerPort: 50051
            - name: http
              containerPort: 8080
            - name: metrics
              containerPort: 9464
          # The metrics port answers /healthz as soon as the process runs, before the models load; the
          # pod has started once they have loaded and been calibrated, i.e. once /readyz says ready.
          # (A server started with no models at all, to load them through the Models API, never gets
          # ready: give it a startupProbe on /healthz instead.)
          startupProbe:
            httpGet:
              path: /readyz
              port: metrics
            periodSeconds: 2
            failureThreshold: 60
          livenessProbe:
            httpGet:
              path: /healthz
              port: metrics
            periodSeconds: 10
            failureThreshold: 3
          # /readyz turns 503 at SIGTERM, before new calls are refused (--drain-delay-s).
          readinessProbe:
            httpGet:
              path: /readyz
              port: metrics
            periodSeconds: 2
            failureThreshold: 1
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: config
              mountPath: /etc/sparseplan/server.json
              subPath: server.json
              readOnly: true
            - name: tls
              mountPath: /etc/sparseplan/tls
              readOnly: true
            - name: keys
              mountPath: /etc/sparseplan/keys
              readOnly: true
      volumes:
        - name: config
          configMap:
            name: sparseplan-config
        - name: tls
          secret:
            secretName: sparseplan-tls
        - name: keys
          secret:
            secretName: sparseplan-keys
