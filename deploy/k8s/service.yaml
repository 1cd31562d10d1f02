# gRPC: a headless Service. HTTP/2 connections are long-lived, so a ClusterIP Service would pin each
# robot's channel to one pod; clients resolve every pod instead and balance themselves
# (target "dns:///sparseplan-grpc.<namespace>.svc.cluster.local:50051", load-balancing policy round_robin).
apiVersion: v1
kind: Service
metadata:
  name: sparseplan-grpc
spec:
  clusterIP: None
  selector:
    app: sparseplan
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
---
# The JSON gateway (one request per HTTP/1.1 call balances fine through a ClusterIP) and the metrics.
apiVersion: v1
kind: Service
metadata:
  name: sparseplan-http
spec:
  selector:
    app: sparseplan
  ports:
    - name: http
      port: 8080
      targetPort: http
    - name: metrics
      port: 9464
      targetPort: metrics
