# POST /v1/render and POST /v1/volumes, retried on another replica even after they reached
# one that died (proxy-next-upstream with non_idempotent): a render is a pure function of its
# body (the same body gives the same frame on every replica, and changes nothing), and an
# upload is stored by content hash (sending it twice stores it once). So a replica's death
# under load loses no frame and no upload. Exact paths win over the Prefix / of ingress.yaml.
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: penumbra-retry-posts
  namespace: penumbra
  labels:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/part-of: penumbra
  annotations:
    nginx.ingress.kubernetes.io/upstream-hash-by: "$http_x_penumbra_volume"
    nginx.ingress.kubernetes.io/proxy-body-size: "4096m"
    nginx.ingress.kubernetes.io/proxy-connect-timeout: "2"
    nginx.ingress.kubernetes.io/proxy-read-timeout: "60"
    nginx.ingress.kubernetes.io/proxy-send-timeout: "60"
    nginx.ingress.kubernetes.io/proxy-next-upstream: "error timeout http_502 http_503 non_idempotent"
    nginx.ingress.kubernetes.io/proxy-next-upstream-tries: "3"
    nginx.ingress.kubernetes.io/proxy-next-upstream-timeout: "60"
    nginx.ingress.kubernetes.io/proxy-request-buffering: "on"
spec:
  ingressClassName: nginx
  rules:
    - host: penumbra.example.com
      http:
        paths:
          - path: /v1/render
            pathType: Exact
            backend:
              service:
                name: penumbra
                port:
                  name: http
          - path: /v1/volumes
            pathType: Exact
            backend:
              service:
                name: penumbra
                port:
                  name: http
