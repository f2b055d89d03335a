# Each job of a sweep is a Ray task (needs the cluster extra: pip install -e '.[cluster]').
# address: host:port (or "auto") joins a running cluster (`ray start --head` on one machine,
# `ray start --address=...` on the others); null joins RAY_ADDRESS or the cluster last started
# on this machine, else starts a Ray instance inside this process.
# Run directories, caches and the grasp checkpoint must be on storage every node sees. Start
# nodes with RAY_worker_niceness=0 in their environment: Ray otherwise runs task workers at
# niceness 15, and they lose their cores to anything else running there.
ray:
  init:
    address: null
    # null: Ray's default; must stay null when joining a running cluster (the plugin would
    # otherwise ask for 75 MB, which ray.init refuses there)
    object_store_memory: null
  remote:
    num_cpus: 1  # CPUs Ray reserves for each job
