# The full method: L_cluster + alpha * L_contrastive (weight decay beta is optim.weight_decay)
_target_: distinct.losses.JointLoss
alpha: 3.0
tau: 0.07
dropout: 0.2               # on g before the cluster softmax (keep 0.8, as the code)
margin: 2.0                # lambda
contrastive_form: code     # code | paper (Eq. 6)
