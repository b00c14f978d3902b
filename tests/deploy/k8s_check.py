#!/usr/bin/python3
"""Checks deploy/k8s/ offline (no cluster, no kubectl): every document parses, and is checked
field by field against the Kubernetes API's schema as Debian's python3-kubernetes models hold
it (unknown fields, wrong types, missing required fields); then what ties the manifests
together: selectors match the pod labels, probes name the daemon's /healthz and /readyz on
a declared port, the Service's and Ingresses' ports and names resolve, the HPA targets the
Deployment, the volume store is a ReadWriteMany claim mounted at PENUMBRA_DATA_DIR, every
PENUMBRA_* setting is a penumbrad flag, and the image's user and port match. Also parses
deploy/compose.yaml. Prints one line per check and 'N passed, N failed'.

    /usr/bin/python3 tests/deploy/k8s_check.py [REPO_ROOT]
"""

import glob
import os
import re
import sys

import yaml

try:
    import kubernetes.client.models as models
except ImportError:  # the schema checks need python3-kubernetes (deploy/setup.sh installs it)
    models = None

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else
                       os.path.join(os.path.dirname(__file__), "..", ".."))
K8S = os.path.join(ROOT, "deploy", "k8s")

results = []


def crashed(kind, value, tb):
    """A manifest too broken for a later check to read: a failure, with the count line."""
    import traceback

    traceback.print_exception(kind, value, tb)
    results.append(("the checks could read the manifests", False, str(value)))
    failed = sum(1 for r in results if not r[1])
    print("FAIL  the checks could not read the manifests: %s: %s" % (kind.__name__, value))
    print("manifests: %d passed, %d failed" % (len(results) - failed, failed))
    sys.exit(1)


sys.excepthook = crashed


def check(name, ok, detail=""):
    results.append((name, bool(ok), detail))
    print("%s  %s%s" % ("ok  " if ok else "FAIL", name, ("  -- " + detail) if detail and not ok
                        else ""))


# -- schema ---------------------------------------------------------------------------------

# apiVersion/kind -> the python3-kubernetes model. Debian's client (API 1.22) predates
# autoscaling/v2, whose schema is autoscaling/v2beta2's.
MODEL_OVERRIDES = {("autoscaling/v2", "HorizontalPodAutoscaler"): "V2beta2HorizontalPodAutoscaler"}


def model_for(api_version, kind):
    if (api_version, kind) in MODEL_OVERRIDES:
        return MODEL_OVERRIDES[(api_version, kind)]
    version = api_version.split("/")[-1]
    return version[0].upper() + version[1:] + kind


def type_errors(value, type_name, path):
    """Every mismatch between `value` and the model type `type_name`."""
    if value is None:
        return []
    if type_name.startswith("list["):
        if not isinstance(value, list):
            return ["%s: a list expected" % path]
        inner = type_name[5:-1]
        return [e for i, v in enumerate(value) for e in type_errors(v, inner, "%s[%d]" % (path, i))]
    if type_name.startswith("dict("):
        if not isinstance(value, dict):
            return ["%s: a map expected" % path]
        inner = type_name[5:-1].split(", ", 1)[1]
        return [e for k, v in value.items() for e in type_errors(v, inner, "%s.%s" % (path, k))]
    simple = {"str": (str,), "int": (int,), "bool": (bool,), "float": (int, float)}
    if type_name in simple:
        ok = isinstance(value, simple[type_name]) and not (
            type_name == "int" and isinstance(value, bool))
        return [] if ok else ["%s: %s expected, got %r" % (path, type_name, value)]
    if type_name in ("object", "datetime", "date"):
        return []  # IntOrString, Quantity, raw JSON
    cls = getattr(models, type_name, None)
    if cls is None:
        return ["%s: unknown model %s" % (path, type_name)]
    if not isinstance(value, dict):
        return ["%s: an object (%s) expected" % (path, type_name)]
    by_json = {j: a for a, j in cls.attribute_map.items()}
    errors = []
    for key, v in value.items():
        if key not in by_json:
            errors.append("%s: unknown field '%s' in %s" % (path, key, type_name))
            continue
        errors += type_errors(v, cls.openapi_types[by_json[key]], path + "." + key)
    return errors


def required_errors(doc, model):
    """Missing required fields, as the client's models enforce them on construction."""
    from kubernetes.client import ApiClient

    try:
        ApiClient()._ApiClient__deserialize(doc, model)
        return []
    except ValueError as e:
        return [str(e)]


# -- load -----------------------------------------------------------------------------------

docs = []  # (file, doc)
for path in sorted(glob.glob(os.path.join(K8S, "*.yaml"))):
    name = os.path.basename(path)
    try:
        with open(path) as f:
            loaded = [d for d in yaml.safe_load_all(f) if d is not None]
        check("%s parses (%d documents)" % (name, len(loaded)), loaded)
    except yaml.YAMLError as e:
        check("%s parses" % name, False, str(e))
        continue
    for d in loaded:
        docs.append((name, d))

objects = [(f, d) for f, d in docs if d.get("kind") != "Kustomization"]
for f, d in objects:
    meta = d.get("metadata") or {}
    label = "%s %s/%s" % (f, d.get("kind"), meta.get("name"))
    check("%s has apiVersion, kind, metadata.name" % label,
          d.get("apiVersion") and d.get("kind") and meta.get("name"))
    if d.get("kind") != "Namespace":
        check("%s is in namespace penumbra" % label, meta.get("namespace") == "penumbra")
    if models is None:
        check("%s schema (python3-kubernetes missing)" % label, False)
        continue
    model = model_for(d["apiVersion"], d["kind"])
    errors = type_errors(d, model, d["kind"]) if hasattr(models, model) else [
        "no model %s for %s %s" % (model, d["apiVersion"], d["kind"])]
    if not errors:
        errors = required_errors(d, model)
    check("%s matches the API schema (%s)" % (label, model), not errors, "; ".join(errors[:5]))


def one(kind, name=None):
    found = [d for _, d in objects if d["kind"] == kind and (name is None or
                                                           d["metadata"]["name"] == name)]
    check("exactly one %s%s" % (kind, " " + name if name else ""), len(found) == 1,
          "found %d" % len(found))
    return found[0] if found else {}


def matches(selector, labels):
    return bool(selector) and all(labels.get(k) == v for k, v in selector.items())


deployment = one("Deployment")
service = one("Service")
hpa = one("HorizontalPodAutoscaler")
pdb = one("PodDisruptionBudget")
pvc = one("PersistentVolumeClaim")
config = one("ConfigMap")
ingresses = [d for _, d in objects if d["kind"] == "Ingress"]
check("at least one Ingress", ingresses)

# -- the Deployment ---------------------------------------------------------------------------
spec = deployment.get("spec", {})
template = spec.get("template", {})
pod_labels = template.get("metadata", {}).get("labels", {})
check("Deployment selector matches its pod labels",
      matches(spec.get("selector", {}).get("matchLabels"), pod_labels))
containers = template.get("spec", {}).get("containers", [])
container = containers[0] if containers else {}
ports = {p.get("name"): p.get("containerPort") for p in container.get("ports", [])}
check("the container declares its http port", "http" in ports)

# The daemon's routes, from the source: the probes must name real ones.
with open(os.path.join(ROOT, "server", "http", "src", "server.cpp")) as f:
    server_cpp = f.read()
routes = set(re.findall(r'server\.Get\("(/[a-z]+)"', server_cpp))
for probe, path in (("livenessProbe", "/healthz"), ("readinessProbe", "/readyz"),
                    ("startupProbe", "/healthz")):
    p = container.get(probe, {}).get("httpGet", {})
    check("%s is GET %s on a declared port" % (probe, path),
          p.get("path") == path and path in routes and
          (p.get("port") in ports or p.get("port") in ports.values()),
          "probe %r, daemon routes %s" % (p, sorted(routes)))
res = container.get("resources", {})
check("the container has cpu and memory requests and limits",
      all(k in res.get(w, {}) for w in ("requests", "limits") for k in ("cpu", "memory")))

# Settings: every PENUMBRA_* in the ConfigMap, the Deployment and compose.yaml is a flag.
with open(os.path.join(ROOT, "server", "daemon", "main.cpp")) as f:
    flags = set(re.findall(r'\{"([a-z-]+)",\s*\{"\1"', f.read()))
flag_envs = {"PENUMBRA_" + n.upper().replace("-", "_") for n in flags}
check("penumbrad's flags were found in main.cpp", len(flags) >= 10, str(sorted(flags)))
settings = dict(config.get("data", {}))
for e in container.get("env", []):
    settings.setdefault(e["name"], e.get("value"))
unknown = sorted(k for k in settings if k.startswith("PENUMBRA_") and k not in flag_envs)
check("every PENUMBRA_* setting is a penumbrad flag", not unknown, "unknown: %s" % unknown)
check("the ConfigMap feeds the container (envFrom)",
      any(s.get("configMapRef", {}).get("name") == config.get("metadata", {}).get("name")
          for s in container.get("envFrom", [])))
check("replicas share the store (PENUMBRA_SHARED_DATA_DIR=1)",
      settings.get("PENUMBRA_SHARED_DATA_DIR") == "1")
check("the daemon listens on all interfaces at the container port",
      settings.get("PENUMBRA_ADDRESS") == "0.0.0.0" and
      str(settings.get("PENUMBRA_PORT")) == str(ports.get("http")))

# The volume store: a ReadWriteMany claim, mounted where PENUMBRA_DATA_DIR points.
check("the volume store claim is ReadWriteMany",
      "ReadWriteMany" in pvc.get("spec", {}).get("accessModes", []))
volumes = {v["name"]: v for v in template.get("spec", {}).get("volumes", [])}
mounts = {m["mountPath"]: m["name"] for m in container.get("volumeMounts", [])}
data_dir = settings.get("PENUMBRA_DATA_DIR")
vol = volumes.get(mounts.get(data_dir), {})
check("PENUMBRA_DATA_DIR (%s) is the shared claim's mount" % data_dir,
      vol.get("persistentVolumeClaim", {}).get("claimName") == pvc.get("metadata", {}).get("name"))

# The image: its user and port are the ones the manifests assume.
with open(os.path.join(ROOT, "deploy", "Containerfile")) as f:
    containerfile = f.read()
uid = re.search(r"--uid (\d+)", containerfile)
expose = re.search(r"^EXPOSE (\d+)", containerfile, re.M)
check("runAsUser is the image's user",
      uid and template["spec"].get("securityContext", {}).get("runAsUser") == int(uid.group(1)))
check("containerPort is the image's EXPOSE", expose and ports.get("http") == int(expose.group(1)))

# -- Service, Ingress, HPA, PDB --------------------------------------------------------------
check("Service selects the Deployment's pods", matches(service.get("spec", {}).get("selector"),
                                                       pod_labels))
service_ports = {p.get("name"): p for p in service.get("spec", {}).get("ports", [])}
check("Service targets the container's port",
      all(p.get("targetPort") in ports or p.get("targetPort") in ports.values()
          for p in service_ports.values()) and service_ports)
for ing in ingresses:
    name = ing["metadata"]["name"]
    ann = ing["metadata"].get("annotations", {})
    backends = [p["backend"]["service"] for r in ing["spec"].get("rules", [])
                for p in r.get("http", {}).get("paths", [])]
    check("Ingress %s routes to the Service's named port" % name,
          backends and all(b["name"] == service["metadata"]["name"] and
                           (b["port"].get("name") in service_ports or
                            b["port"].get("number") in [p.get("port") for p in
                                                        service_ports.values()])
                           for b in backends))
    check("Ingress %s hashes on the volume id header" % name,
          "x_penumbra_volume" in ann.get("nginx.ingress.kubernetes.io/upstream-hash-by", ""))
    retry = ann.get("nginx.ingress.kubernetes.io/proxy-next-upstream", "")
    paths = sorted(p["path"] for r in ing["spec"]["rules"] for p in r["http"]["paths"])
    # Only the pure, content-addressed POSTs may be retried after reaching a replica.
    allowed = paths and set(paths) <= {"/v1/render", "/v1/volumes"}
    check("Ingress %s retries non-idempotent requests only on /v1/render, /v1/volumes" % name,
          ("non_idempotent" not in retry) or allowed, "paths %s, retry %r" % (paths, retry))
    check("Ingress %s takes volume-sized bodies" % name,
          ann.get("nginx.ingress.kubernetes.io/proxy-body-size", "").endswith(("m", "g")))
target = hpa.get("spec", {}).get("scaleTargetRef", {})
check("HPA scales the Deployment", target.get("kind") == "Deployment" and
      target.get("name") == deployment.get("metadata", {}).get("name"))
hpa_min, hpa_max = hpa["spec"].get("minReplicas", 1), hpa["spec"].get("maxReplicas", 0)
check("HPA min <= max and min >= 2", isinstance(hpa_min, int) and isinstance(hpa_max, int) and
      2 <= hpa_min <= hpa_max)
check("PDB selects the Deployment's pods",
      matches(pdb.get("spec", {}).get("selector", {}).get("matchLabels"), pod_labels))
check("PDB leaves replicas running", pdb.get("spec", {}).get("maxUnavailable") is not None or
      pdb.get("spec", {}).get("minAvailable") is not None)

# -- kustomization and compose ---------------------------------------------------------------
kust = [d for _, d in docs if d.get("kind") == "Kustomization"]
files = sorted(os.path.basename(p) for p in glob.glob(os.path.join(K8S, "*.yaml"))
               if not p.endswith("kustomization.yaml"))
check("kustomization.yaml lists every manifest",
      kust and sorted(kust[0].get("resources", [])) == files,
      "%s vs %s" % (kust and kust[0].get("resources"), files))
compose_path = os.path.join(ROOT, "deploy", "compose.yaml")
try:
    with open(compose_path) as f:
        compose = yaml.safe_load(f)
    svc = (compose.get("services") or {}).get("penumbra", {})
    env = svc.get("environment", {})
    env = dict(e.split("=", 1) for e in env) if isinstance(env, list) else env
    bad = sorted(k for k in env if k.startswith("PENUMBRA_") and k not in flag_envs)
    check("compose.yaml parses, has a penumbra service with an image or build",
          svc and ("image" in svc or "build" in svc))
    check("compose.yaml's PENUMBRA_* settings are penumbrad flags", not bad, str(bad))
    check("compose.yaml's health check and data volume",
          "healthcheck" in svc and any("/var/lib/penumbra" in str(v)
                                       for v in svc.get("volumes", [])))
except (OSError, yaml.YAMLError) as e:
    check("compose.yaml parses", False, str(e))

failed = sum(1 for r in results if not r[1])
print("manifests: %d passed, %d failed" % (len(results) - failed, failed))
sys.exit(1 if failed else 0)
