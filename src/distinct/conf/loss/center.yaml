# A-Center-Cont: center loss + alpha * contrastive
_target_: distinct.losses.CenterContrastiveLoss
alpha: 3.0
margin: 2.0
contrastive_form: code
