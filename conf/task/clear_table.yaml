defaults:
  - /schema/task@_here_: clear_table
  - _self_
