# The submitit submission path of submitit_slurm, with every job a process on this machine
# (needs the cluster extra: pip install -e '.[cluster]'); for trying a Slurm sweep locally.
cpus_per_task: 2  # CPUs of each job; torch uses torch_threads of them
timeout_min: 120  # time limit of each job, minutes
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
