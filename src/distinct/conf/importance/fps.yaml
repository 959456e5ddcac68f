# Farthest point sampling order (random start per seed): the first n points are kept
_target_: distinct.evaluation.importance.FPSImportance
name: fps
max_points: 1024            # FPS order of the first 1,024 points (the largest n); rest 0
