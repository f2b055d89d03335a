defaults:
  - /schema/task@_here_: open_ended
  - _self_
