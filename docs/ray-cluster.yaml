# Ray cluster for `chair-imagination evaluate --executor ray` (see docs/ray.md).
#
# On-premises / fixed machines ("local" provider): a head and N workers reachable over ssh,
# all with the same Python (3.11+) and a shared filesystem mounted at /shared on every node:
#
#   /shared/chair-imagination   a checkout of this project (installed editable on every node)
#   /shared/data/...            the datasets (labels.csv + meshes), same path on every node
#   /shared/runs/...            the output folders (--out): results.jsonl, trials/, renders/
#   /shared/cache/chair-imagination   the decomposition cache (CHAIR_IMAGINATION_CACHE)
#
#   ray up docs/ray-cluster.yaml            # start (or update) the cluster
#   ray exec docs/ray-cluster.yaml --tmux \
#     'CHAIR_IMAGINATION_CACHE=/shared/cache/chair-imagination chair-imagination evaluate \
#        /shared/data/modelnet40 --out /shared/runs/mn40-fast --preset fast \
#        --executor ray --address auto --timeout 1800'
#   ray attach docs/ray-cluster.yaml --tmux # watch it; detach with ctrl-b d
#   ray down docs/ray-cluster.yaml          # stop everything (results stay on /shared)
#
# For a cloud provider replace `provider:` (and add `available_node_types:`) as in Ray's
# examples (ray/autoscaler/aws/example-full.yaml etc.); everything below the provider stays.

cluster_name: chair-imagination

provider:
  type: local
  head_ip: 10.0.0.1            # EDIT: the head node
  worker_ips:                  # EDIT: the worker nodes
    - 10.0.0.2
    - 10.0.0.3
    - 10.0.0.4

auth:
  ssh_user: ubuntu             # EDIT
  ssh_private_key: ~/.ssh/id_ed25519   # EDIT

# With the local provider every listed worker is started; the autoscaler does not add machines.
max_workers: 3                 # EDIT: the number of worker_ips
upscaling_speed: 1.0
idle_timeout_minutes: 60

# Nothing to copy: the code, the data and the outputs live on /shared.
file_mounts: {}
cluster_synced_files: []
file_mounts_sync_continuously: false
rsync_exclude: []
rsync_filter: []

# Runs once per node before setup (e.g. mount the shared filesystem).
initialization_commands: []
  # - sudo mount -t nfs fileserver:/export/shared /shared

setup_commands:
  # The same code and the same versions on every node: a worker's verdict records its versions.
  - python3 -m pip install -q -e '/shared/chair-imagination[ray]'
  - mkdir -p /shared/cache/chair-imagination /shared/runs

head_setup_commands: []
worker_setup_commands: []

# One Ray CPU per core: the executor starts one actor (one object at a time) per CPU.
head_start_ray_commands:
  - ray stop
  - ulimit -n 65536; ray start --head --port=6379 --autoscaling-config=~/ray_bootstrap_config.yaml --dashboard-host=0.0.0.0

worker_start_ray_commands:
  - ray stop
  - ulimit -n 65536; ray start --address=$RAY_HEAD_IP:6379
