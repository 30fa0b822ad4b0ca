# Snakemake profile for Kubernetes: `snakemake --profile config/profiles/kubernetes`.
# Needs snakemake-executor-plugin-kubernetes and snakemake-storage-plugin-fs (pinned in
# environments/requirements.txt) and a kube config (or an in-cluster service account).
# Every job is a pod of `container-image` with an empty working folder: no shared file system.
# The workflow's sources go to the pod as an archive through the default storage; every work-folder
# file goes through it too (here the fs provider on a ReadWriteMany volume claim `dexdata`
# mounted at /mnt/dexdata in every job pod, and at the same path where this Snakemake runs).
# Files outside the work folder (hand descriptions in site-packages, object meshes) are local():
# the image or the deployed sources provide them (docs/scaling.md). Only dry-run here: no cluster.
executor: kubernetes
jobs: 100
container-image: dexdata:0.1.0
default-storage-provider: fs
default-storage-prefix: /mnt/dexdata
kubernetes-namespace: default
kubernetes-persistent-volumes:
  - dexdata:/mnt/dexdata
rerun-incomplete: true
# The heavy rules carry mem_mb (the pod's memory request), runtime and gpu themselves; the plugin
# refuses a `gpu` request without a vendor, hence gpu_manufacturer (read only by jobs with gpu).
# disk_mb is the pod's ephemeral-storage request: Snakemake's own default, twice the inputs, but
# 1 GB instead of 50 GB for jobs without inputs (procedural objects).
default-resources:
  mem_mb: 1000
  runtime: 10
  disk_mb: "max(2 * input.size_mb, 1000)"
  gpu_manufacturer: nvidia
