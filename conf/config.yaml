# mvlab run configuration. Every key is typed by mvlab/run/config.py.
defaults:
  - mvlab_schema
  # before task: a task that reads a dataset (open_ended, offline_cv) makes source=dataset its
  # default; source=live runs the simulator, source=replay reads source.path
  - source: live
  - task: clear_table
  # the best setup a laptop affords (README): RGB through EfficientNet-Lite0 on 12 sphere views;
  # the paper's depth setting is `modality=depth views=orthographic`
  - views: sphere
  - modality: rgb
  - dataset: synthetic
  - _self_

seed: 0

hydra:
  # microseconds and a short id of the process: two runs started together never share one
  run:
    dir: recordings/${task.name}/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}-${run_id:}
  sweep:
    dir: recordings/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}-${run_id:}
    subdir: ${hydra.job.num}
  help:
    app_name: mvlab
    template: |-
      mvlab: simultaneous multi-view object recognition and grasping in open-ended domains
      (Kasaei et al.). One command runs one task; every run writes its own directory under
      recordings/ with session.mcap (the recording), summary.json (its figures) and .hydra/.

      Tasks (task=NAME; the task group below lists every one):
        clear_table    teach, recognise, ask when unsure, grasp and sort a table (default)
        open_ended     simulated-user experiments of open-ended category learning
        offline_cv     k-fold train-then-test cross-validation: instance and class accuracy
        make_dataset   render the synthetic turntable dataset into one cached recording
        scene_capture  a live pybullet scene (isolated / packed / pile / clutter) on camera
        grasp_eval     grasp methods side by side on the same seeded scenes
        grasp_data     grasp labels made in simulation, in resumable shards
        train_grasp    train the grasp network on the recorded grasp data

      Examples:
        mvlab task=open_ended                      # open-ended session: RGB, sphere views
        mvlab task=open_ended modality=depth views=orthographic   # the paper's depth setting
        mvlab -m views=orthographic,orbit,sphere modality=depth,rgb seed=0,1    # a sweep

      Settings are key=value (mvlab --cfg job prints them all; README.md explains them);
      -m runs a sweep over comma-separated values; mvlab --hydra-help lists Hydra's flags.
      Config groups (GROUP=OPTION):
      $APP_CONFIG_GROUPS
  callbacks:
    summary_table:
      _target_: mvlab.run.callbacks.SummaryTable
  job:
    chdir: false
