# penumbrad replicas. Each renders on its own device (lavapipe on the node's CPUs here; for
# NVIDIA GPUs use the image from deploy/Containerfile.nvidia and the commented lines below).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: penumbra
  namespace: penumbra
  labels:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/component: renderer
    app.kubernetes.io/part-of: penumbra
spec:
  replicas: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: penumbra
      app.kubernetes.io/component: renderer
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: penumbra
        app.kubernetes.io/component: renderer
        app.kubernetes.io/part-of: penumbra
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # SIGTERM: the pod leaves the Service (readiness fails with 503 while draining), frames
      # in flight finish, penumbrad exits. The daemon's deadline (30 s) bounds the drain.
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # Spread replicas over nodes: one node's loss takes one replica.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: penumbra
              app.kubernetes.io/component: renderer
      containers:
        - name: penumbrad
          # Built by deploy/Containerfile and pushed to your registry.
          image: registry.example.com/penumbra:latest
          imagePullPolicy: IfNotPresent
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          envFrom:
            - configMapRef:
                name: penumbra-config
          env:
            # An access token, if the service is not behind an authenticating proxy:
            # - name: PENUMBRA_TOKEN
            #   valueFrom:
            #     secretKeyRef: {name: penumbra-token, key: token}
            - name: XDG_CACHE_HOME  # Mesa's caches: not on the shared volume
              value: /tmp/cache
          # Liveness: the process answers at all (never depends on the queue). Readiness: it
          # can take frames (503 while draining), so the Service and the Ingress stop sending.
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 30
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          # Requests are what a replica needs to render one frame at a time at full speed
          # on lavapipe (its threads use the CPUs it gets); limits bound host memory: the
          # host cache plus the device budget plus frames in flight.
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              cpu: "4"
              memory: 6Gi
              # nvidia.com/gpu: 1
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: volumes
              mountPath: /var/lib/penumbra
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: volumes
          persistentVolumeClaim:
            claimName: penumbra-volumes
        - name: tmp
          emptyDir: {}
      # NVIDIA GPUs (the NVIDIA device plugin and container toolkit on the nodes):
      # runtimeClassName: nvidia
      # nodeSelector:
      #   nvidia.com/gpu.present: "true"
