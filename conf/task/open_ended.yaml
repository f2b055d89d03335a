defaults:
  - /schema/task@_here_: open_ended
  # this task reads the views of dataset= (source=replay reads a recording instead)
  - override /source@_global_.source: dataset
  - _self_
