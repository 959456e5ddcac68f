# Point-cloud saliency (Zheng et al. ICCV 2019) of the reference classifier. SUPERVISED:
# uses the class labels of the scored clouds.
_target_: distinct.evaluation.importance.SaliencyImportance
name: saliency
classifier: ${classifier.ckpt}
alpha: 1.0
batch_size: 32
device: ${device}
