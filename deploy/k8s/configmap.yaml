# penumbrad's settings: every flag is an environment variable PENUMBRA_<FLAG> (penumbrad
# --help lists them). The Deployment takes all of these with envFrom; secrets (PENUMBRA_TOKEN)
# belong in a Secret, see deployment.yaml.
apiVersion: v1
kind: ConfigMap
metadata:
  name: penumbra-config
  namespace: penumbra
  labels:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/part-of: penumbra
data:
  PENUMBRA_ADDRESS: "0.0.0.0"
  PENUMBRA_PORT: "8080"
  PENUMBRA_DATA_DIR: /var/lib/penumbra
  # Every replica mounts the same volume store (penumbra-volumes, ReadWriteMany): a volume
  # uploaded through one replica is read from disk by the others.
  PENUMBRA_SHARED_DATA_DIR: "1"
  # Within the container's memory limit (deployment.yaml): volumes in host memory, device
  # memory for volumes and frames (lavapipe's "device" memory is host memory too).
  PENUMBRA_HOST_CACHE_MIB: "1536"
  PENUMBRA_DEVICE_BUDGET_MIB: "2048"
  PENUMBRA_QUEUE_LENGTH: "32"
  PENUMBRA_DEADLINE_MS: "30000"
  PENUMBRA_MAX_BODY_MIB: "1024"
  PENUMBRA_THREADS: "16"
  PENUMBRA_ACCESS_LOG: "1"
