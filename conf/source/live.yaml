kind: live
