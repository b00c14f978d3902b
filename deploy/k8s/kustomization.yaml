# kubectl apply -k deploy/k8s/   (set the image below, and the PVC's storageClassName)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: penumbra
resources:
  - namespace.yaml
  - configmap.yaml
  - pvc.yaml
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
  - ingress.yaml
  - ingress-render.yaml
images:
  - name: registry.example.com/penumbra
    newName: registry.example.com/penumbra
    newTag: latest
