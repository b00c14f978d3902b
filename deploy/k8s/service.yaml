# The replicas behind one name. The Ingress (ingress-nginx) balances on the pods' endpoints
# itself, hashing on the volume id; inside the cluster, clients may use this Service directly
# (round robin: correct, only with fewer cache hits).
apiVersion: v1
kind: Service
metadata:
  name: penumbra
  namespace: penumbra
  labels:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/part-of: penumbra
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/component: renderer
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
