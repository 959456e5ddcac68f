# PCA surface variation of the k nearest neighbours
_target_: distinct.evaluation.importance.CurvatureImportance
name: curvature
k: 16
