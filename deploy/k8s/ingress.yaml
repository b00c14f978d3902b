# ingress-nginx in front of the replicas, with the routing of deploy/nginx.conf: consistent
# hashing on the volume id, so each replica's host and device caches stay warm. Clients send
# the id in the X-Penumbra-Volume header (a render's body holds it too, but the balancer does
# not read bodies). penumbrad ignores the header: a wrong one costs cache hits, never a wrong
# frame. Requests without it (uploads, listings) all hash the empty key, so they go to one
# replica; to spread them instead, define the key in the controller's ConfigMap (needs
# snippets allowed) and hash on that:
#   http-snippet: |
#     map $http_x_penumbra_volume $penumbra_route {
#       ""      $request_id;
#       default $http_x_penumbra_volume;
#     }
#   and here: nginx.ingress.kubernetes.io/upstream-hash-by: "$penumbra_route"
#
# Retries: ingress-nginx's proxy-next-upstream applies to every location of this Ingress.
# 'non_idempotent' is off (the default), so a POST that reached a replica which then died is
# not sent again; for POST /v1/render (a pure function of its body) and POST /v1/volumes
# (content-addressed: storing twice stores once), which are safe to send again, see
# ingress-render.yaml, a second Ingress for those two paths with non_idempotent on.
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: penumbra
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
    nginx.ingress.kubernetes.io/proxy-next-upstream: "error timeout http_502 http_503"
    nginx.ingress.kubernetes.io/proxy-next-upstream-tries: "3"
    nginx.ingress.kubernetes.io/proxy-next-upstream-timeout: "60"
    nginx.ingress.kubernetes.io/proxy-request-buffering: "on"
spec:
  ingressClassName: nginx
  rules:
    - host: penumbra.example.com
      http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: penumbra
                port:
                  name: http
