kind: dataset
