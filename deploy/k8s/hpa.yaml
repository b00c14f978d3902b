# More replicas when the renderers are busy. On lavapipe rendering is CPU work, so CPU
# utilisation (of the requests: 2 CPUs a pod) tracks load well; with GPUs, scale on a custom
# metric instead, e.g. penumbra_queue_depth from /metrics through prometheus-adapter
# (commented). Scaling down is slow: a new replica starts with cold caches.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: penumbra
  namespace: penumbra
  labels:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/part-of: penumbra
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: penumbra
  minReplicas: 3
  maxReplicas: 12
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
    # - type: Pods
    #   pods:
    #     metric:
    #       name: penumbra_queue_depth
    #     target:
    #       type: AverageValue
    #       averageValue: "4"
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 30
      policies:
        - type: Pods
          value: 2
          periodSeconds: 60
    scaleDown:
      stabilizationWindowSeconds: 600
      policies:
        - type: Pods
          value: 1
          periodSeconds: 300
