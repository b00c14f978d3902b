# Everything Penumbra runs lives in one namespace.
apiVersion: v1
kind: Namespace
metadata:
  name: penumbra
  labels:
    app.kubernetes.io/part-of: penumbra
