# Voluntary disruptions (node drains, upgrades) take at most one replica at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: penumbra
  namespace: penumbra
  labels:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/part-of: penumbra
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: penumbra
      app.kubernetes.io/component: renderer
