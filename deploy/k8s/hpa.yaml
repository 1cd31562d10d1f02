# Scale on queueing, not CPU: a busy server runs its cores at 100% by design (batching fills them), so
# CPU says nothing about whether robots wait. The metric is the per-pod rate of queue time per job,
# from the sparseplan_queue_seconds histogram; it needs a custom-metrics adapter (e.g. prometheus-adapter)
# with a rule like
#   seriesQuery: 'sparseplan_queue_seconds_sum'
#   name: {as: "sparseplan_queue_seconds_per_job"}
#   metricsQuery: 'sum(rate(sparseplan_queue_seconds_sum{<<.LabelMatchers>>}[1m])) by (<<.GroupBy>>)
#                  / sum(rate(sparseplan_queue_seconds_count{<<.LabelMatchers>>}[1m])) by (<<.GroupBy>>)'
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: sparseplan
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: sparseplan
  minReplicas: 2
  maxReplicas: 16
  metrics:
    - type: Pods
      pods:
        metric:
          name: sparseplan_queue_seconds_per_job
        target:
          type: AverageValue
          averageValue: 20m   # 20 ms of queueing per job
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
