# Each job of a sweep is one task of a Slurm job array, submitted with sbatch through submitit
# (needs the cluster extra: pip install -e '.[cluster]'). Run directories, caches and the
# grasp checkpoint must be on storage every node sees.
partition: null  # Slurm partition (sbatch --partition); null: the cluster's default
cpus_per_task: 2  # CPUs of each job; torch uses torch_threads of them
mem_gb: 8  # memory of each job, GB
timeout_min: 120  # time limit of each job, minutes
array_parallelism: 64  # jobs of the array running at once
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
