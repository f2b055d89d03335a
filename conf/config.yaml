# mvlab run configuration. Every key is typed by mvlab/run/config.py.
defaults:
  - mvlab_schema
  - task: clear_table
  - views: orthographic
  - modality: depth
  - dataset: synthetic
  - source: live
  - _self_

seed: 0

hydra:
  run:
    dir: recordings/${task.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: recordings/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    summary_table:
      _target_: mvlab.run.callbacks.SummaryTable
  job:
    chdir: false
