# The shared volume store: one ReadWriteMany volume that every replica mounts at
# /var/lib/penumbra (NFS, CephFS, EFS, Azure Files, Filestore...: set storageClassName to
# one of your cluster's RWX classes). Volumes are files named by their content hash, written
# to a temporary name and renamed into place, so replicas never see a partial one.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: penumbra-volumes
  namespace: penumbra
  labels:
    app.kubernetes.io/name: penumbra
    app.kubernetes.io/part-of: penumbra
spec:
  accessModes:
    - ReadWriteMany
  # storageClassName: nfs-client
  resources:
    requests:
      storage: 100Gi
