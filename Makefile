# Two entry points for users: `make run` and `make test`. Both bootstrap .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.mvlab-installed

.PHONY: run test bench lint clean-venv grasp-model recognition-table grasp-table paper \
	paper-recognition paper-grasp report

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "mvlab needs Python >= 3.11, found " + sys.version'
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# torch first, pinned: this is the CPU build; an unpinned torch pulls a multi-GB CUDA build
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e '.[dev,cluster]'
	touch $(STAMP)

# The default task (clear_table) as a short session: one round, 5 objects of 5 categories drawn
# from the first 10 of the library (a small turntable dataset to teach from). The quick
# open-ended session: make run RUN_ARGS="task=open_ended dataset.categories=10 experiments=1"
RUN_ARGS ?= task=clear_table dataset.categories=10

run: $(STAMP)
	$(BIN)/mvlab $(RUN_ARGS)

test: $(STAMP)
	$(BIN)/python -m pytest -q

# OpenMP threads that spin while waiting distort timings whenever another job shares the CPU.
bench: $(STAMP)
	mkdir -p recordings/bench
	for b in bench/*.py; do \
		name=$$(basename $$b .py); \
		OMP_WAIT_POLICY=PASSIVE $(BIN)/python $$b --json recordings/bench/$$name.json || exit 1; \
	done

# Dense grasp labels on the full simulated geometry, a sample verified by lift tests (two
# processes on disjoint shards of the cache; re-running resumes), then the grasp network trained
# on them and shipped. Sphere grasp views. The shipped network (session 15) used the 132 shards
# below (settings hash 1c70c5c3216a3636; about 80 minutes of both cores) and trained in 15
# minutes on one thread; README "Shipped checkpoint".
grasp-model: $(STAMP)
	$(BIN)/mvlab task=grasp_data views=sphere task.shards=200 task.shard_stop=62 & \
	$(BIN)/mvlab task=grasp_data views=sphere task.shards=200 task.shard_start=100 task.shard_stop=170 & \
	wait
	$(BIN)/mvlab task=train_grasp views=sphere task.epochs=20 task.learning_rate=0.001 \
		task.skip_connections=true task.down_input=true torch_threads=1 \
		task.output=mvlab/models/weights/grasp_net.pt

# The grasp evaluation table of the README (paper Table III plus pile and clutter rows): every
# method x scenario on the YCB set (seed 0), the isolated rows again on seed 1, and one
# placement of every held-out library instance (seeds 0 and 1); the default sphere grasp views
# (task.grasp_views, the views the network trains on); Hydra sweeps running two jobs at a time
# (joblib launcher, one torch thread each), then the table recomputed from the recordings.
# About 45 minutes on 2 cores.
GRASP_TABLE := recordings/grasp_table
GRASP_METHODS := ours,ours_topdown,ours_random,ours_steepest,antipodal,antipodal_3d,scene_topdown
GRASP_SWEEP := $(BIN)/mvlab -m task=grasp_eval task.progress=false torch_threads=1 \
	hydra/launcher=joblib hydra.launcher.n_jobs=2
grasp-table: $(STAMP)
	$(GRASP_SWEEP) task.scenario=isolated,pile,packed,clutter task.method=$(GRASP_METHODS) \
		hydra.sweep.dir=$(GRASP_TABLE)
	$(GRASP_SWEEP) task.scenario=isolated task.method=$(GRASP_METHODS) seed=1 \
		hydra.sweep.dir=recordings/grasp_eval/isolated-seed1
	$(GRASP_SWEEP) task.object_set=library_heldout task.rounds=1 \
		task.method=ours,ours_steepest,antipodal seed=0,1 \
		hydra.sweep.dir=recordings/grasp_eval/library-heldout
	$(BIN)/python -m analysis.grasp_table $(GRASP_TABLE) recordings/grasp_eval \
		-o $(GRASP_TABLE)/grasp.md

# The open-ended table of the README: 3 view setups x 3 modalities x 2 poolings, 10 experiments
# each; the depth rows again with task.alpha=1e-30; stacked EfficientNet-Lite RGB encoders (the
# tuned best setup also on held-out seeds 10-19); the uniform-prior ablation; the baselines
# (GOOD-like descriptor with the category model and with the nearest-neighbour learner; the
# nearest-neighbour learner on the learned features); and the offline 10-fold table (its depth
# rows also with task.alpha=1e-30). Each view is encoded once per encoder (a stack
# reuses its parts' caches). Several hours on 2 cores.
TABLE := recordings/table
SETUPS := views=orthographic,orbit,sphere modality=depth,rgb,rgbd pooling=max,append
STACK := efficientnet_lite0+efficientnet_lite2
STACK3 := efficientnet_lite0+efficientnet_lite1+efficientnet_lite2
recognition-table: $(STAMP)
	$(BIN)/mvlab -m task=open_ended $(SETUPS) hydra.sweep.dir=$(TABLE)/learned
	$(BIN)/mvlab -m task=open_ended views=orthographic,orbit,sphere modality=depth task.alpha=1e-30 \
		hydra.sweep.dir=$(TABLE)/learned-depth-alpha
	$(BIN)/mvlab task=open_ended views=sphere views.azimuths=6 views.elevations=4 modality=rgb \
		modality.rgb_resolution=96 hydra.run.dir=$(TABLE)/learned/sphere-6x4
	$(BIN)/mvlab task=open_ended views=orthographic modality=rgb views.hole_radius=0 \
		hydra.run.dir=$(TABLE)/learned/no-hole-fill
	$(BIN)/mvlab task=open_ended views=sphere modality=rgb modality.rgb_encoder=efficientnet_lite2 \
		hydra.run.dir=$(TABLE)/learned/sphere-lite2
	$(BIN)/mvlab task=open_ended views=sphere modality=rgb modality.rgb_encoder=$(STACK) \
		hydra.run.dir=$(TABLE)/learned/sphere-stack
	$(BIN)/mvlab task=open_ended views=sphere modality=rgb modality.rgb_encoder=$(STACK) \
		modality.sharpen=6 task.alpha=1e-12 hydra.run.dir=$(TABLE)/learned/sphere-stack-tuned
	$(BIN)/mvlab task=open_ended views=sphere modality=rgb modality.rgb_encoder=$(STACK3) \
		hydra.run.dir=$(TABLE)/learned/sphere-stack3
	$(BIN)/mvlab task=open_ended views=sphere modality=rgb modality.rgb_encoder=$(STACK3) \
		modality.sharpen=6 task.alpha=1e-12 hydra.run.dir=$(TABLE)/learned/sphere-stack3-tuned
	$(BIN)/mvlab task=open_ended views=sphere modality=rgb modality.rgb_encoder=$(STACK3) \
		modality.sharpen=6 task.alpha=1e-12 seed=10 \
		hydra.run.dir=$(TABLE)/learned/sphere-stack3-tuned-seed10
	$(BIN)/mvlab task=open_ended views=sphere modality=rgb task.prior=uniform \
		hydra.run.dir=$(TABLE)/learned/sphere-uniform-prior
	$(BIN)/mvlab -m task=open_ended task.representation=good \
		task.agent=category_model,nearest_neighbour hydra.sweep.dir=$(TABLE)/good
	$(BIN)/mvlab -m task=open_ended task.agent=nearest_neighbour views=orthographic \
		modality=rgb,rgbd pooling=append hydra.sweep.dir=$(TABLE)/nearest_neighbour
	$(BIN)/mvlab -m task=offline_cv $(SETUPS) hydra.sweep.dir=$(TABLE)/offline
	$(BIN)/mvlab -m task=offline_cv views=orthographic,orbit,sphere modality=depth task.alpha=1e-30 \
		hydra.sweep.dir=$(TABLE)/offline-depth-alpha
	$(BIN)/mvlab task=offline_cv views=sphere modality=rgb modality.rgb_encoder=$(STACK3) \
		modality.sharpen=6 task.alpha=1e-12 hydra.run.dir=$(TABLE)/offline-stack3
	$(BIN)/python -m analysis.open_ended_table $(TABLE) -o $(TABLE)/open_ended.md
	$(BIN)/python -m analysis.offline_table $(TABLE) -o $(TABLE)/offline.md

# The paper's whole grid in one command, every job through the configured launcher:
# LAUNCHER=joblib (this machine, 2 jobs at a time), ray (a running cluster: `ray start --head`,
# address via LAUNCH_ARGS) or submitit_slurm (LAUNCH_ARGS=hydra.launcher.partition=NAME ...).
# The runs of recognition-table and grasp-table as sweeps under recordings/paper, then every
# README results block and docs/figures from those recordings (make report over them). resume=true: re-running after an interruption runs only
# the unfinished jobs. Paths are absolute because cluster workers do not share this directory.
# One torch thread per job where a job gets one core (joblib's 2 workers, Ray's num_cpus=1).
# The encoder sweep lists Lite2 and the three-network stack first: its first two jobs then
# encode with different networks at once (jobs needing the same network's features split them).
# Its two halves run alone too: paper-recognition (1 h 46 min on 2 cores from a cache without
# features, session 20), paper-grasp (the grasp grid, about 40 minutes on 2 cores).
LAUNCHER ?= joblib
LAUNCH_ARGS_joblib := hydra.launcher.n_jobs=2 torch_threads=1
LAUNCH_ARGS_ray := hydra.launcher.ray.init.address=auto torch_threads=1
LAUNCH_ARGS ?= $(LAUNCH_ARGS_$(LAUNCHER))
PAPER := $(CURDIR)/recordings/paper
SWEEP = $(BIN)/mvlab -m hydra/launcher=$(LAUNCHER) $(LAUNCH_ARGS) resume=true \
	cache_dir=$(CURDIR)/recordings/cache grasp_checkpoint=$(CURDIR)/mvlab/models/weights/grasp_net.pt
TUNED := views=sphere modality=rgb modality.sharpen=6 task.alpha=1e-12
PAPER_GRASP := task=grasp_eval task.progress=false torch_threads=1 \
	task.object_root=$(abspath $(CURDIR)/../shared/ycb)
paper: paper-recognition paper-grasp
	$(BIN)/python -m analysis.report recordings/paper -o docs/figures --readme README.md

paper-recognition: $(STAMP)
	$(SWEEP) task=open_ended $(SETUPS) hydra.sweep.dir=$(PAPER)/recognition/learned
	$(SWEEP) task=open_ended views=sphere modality=rgb \
		modality.rgb_encoder=efficientnet_lite2,$(STACK3),$(STACK) \
		hydra.sweep.dir=$(PAPER)/recognition/sphere-encoders
	$(SWEEP) task=open_ended $(TUNED) modality.rgb_encoder=$(STACK),$(STACK3) \
		hydra.sweep.dir=$(PAPER)/recognition/sphere-tuned
	$(SWEEP) task=open_ended $(TUNED) modality.rgb_encoder=$(STACK3) seed=10 \
		hydra.sweep.dir=$(PAPER)/recognition/sphere-tuned-seed10
	$(SWEEP) task=open_ended views=sphere views.azimuths=6 views.elevations=4 modality=rgb \
		modality.rgb_resolution=96 hydra.sweep.dir=$(PAPER)/recognition/sphere-6x4
	$(SWEEP) task=open_ended views=orthographic modality=rgb views.hole_radius=0 \
		hydra.sweep.dir=$(PAPER)/recognition/no-hole-fill
	$(SWEEP) task=open_ended views=sphere modality=rgb task.prior=uniform \
		hydra.sweep.dir=$(PAPER)/recognition/uniform-prior
	$(SWEEP) task=open_ended views=orthographic,orbit,sphere modality=depth task.alpha=1e-30 \
		hydra.sweep.dir=$(PAPER)/recognition/depth-alpha
	$(SWEEP) task=open_ended task.representation=good \
		task.agent=category_model,nearest_neighbour hydra.sweep.dir=$(PAPER)/recognition/good
	$(SWEEP) task=open_ended task.agent=nearest_neighbour views=orthographic \
		modality=rgb,rgbd pooling=append hydra.sweep.dir=$(PAPER)/recognition/nearest_neighbour
	$(SWEEP) task=offline_cv $(SETUPS) hydra.sweep.dir=$(PAPER)/recognition/offline
	$(SWEEP) task=offline_cv views=orthographic,orbit,sphere modality=depth task.alpha=1e-30 \
		hydra.sweep.dir=$(PAPER)/recognition/offline-depth-alpha
	$(SWEEP) task=offline_cv $(TUNED) modality.rgb_encoder=$(STACK3) \
		hydra.sweep.dir=$(PAPER)/recognition/offline-stack3
	$(BIN)/python -m analysis.open_ended_table $(PAPER)/recognition -o $(PAPER)/open_ended.md
	$(BIN)/python -m analysis.offline_table $(PAPER)/recognition -o $(PAPER)/offline.md

paper-grasp: $(STAMP)
	$(SWEEP) $(PAPER_GRASP) task.method=$(GRASP_METHODS) task.scenario=isolated,pile,packed,clutter \
		hydra.sweep.dir=$(PAPER)/grasp/table
	$(SWEEP) $(PAPER_GRASP) task.method=$(GRASP_METHODS) task.scenario=isolated seed=1 \
		hydra.sweep.dir=$(PAPER)/grasp/isolated-seed1
	$(SWEEP) $(PAPER_GRASP) task.object_set=library_heldout task.rounds=1 \
		task.method=ours,ours_steepest,antipodal seed=0,1 hydra.sweep.dir=$(PAPER)/grasp/library-heldout
	$(BIN)/python -m analysis.grasp_table $(PAPER)/grasp -o $(PAPER)/grasp.md

# The README's results blocks (<!-- report:NAME --> ... <!-- /report:NAME -->) and the figures in
# docs/figures/ (each < 200 KB), rebuilt from the recordings of recognition-table and grasp-table
# (REPORT_ROOTS=recordings/paper for those of `make paper`); the whole report: docs/figures/report.md
# The recognition roots are the run dirs recognition-table writes (one-off runs elsewhere under
# $(TABLE) stay out of its tables); every grasp_eval run under recordings/grasp_eval counts. A
# missing root or recording set is one line of output; its README block stays as it was.
REPORT_ROOTS ?= $(addprefix $(TABLE)/,learned learned-depth-alpha good nearest_neighbour offline \
	offline-depth-alpha offline-stack3) \
	$(GRASP_TABLE) recordings/grasp_eval
report: $(STAMP)
	$(BIN)/python -m analysis.report $(REPORT_ROOTS) -o docs/figures \
		--readme README.md

lint: $(STAMP)
	$(BIN)/ruff check .

clean-venv:
	rm -rf $(VENV)
