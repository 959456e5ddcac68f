# Population rarity: mean distance of a point to the nearest point of each reference shape
# (training-free; aligned collections only). The reference is the task's `reference_collection`
# collection (the training shapes of the evaluated data).
_target_: distinct.evaluation.importance.RarityImportance
name: rarity
reference: ${task.reference_collection}
max_reference: 200
