"""The paper's three applications, one module each, run with ``python apps.py app=<name>``.

- :mod:`distinct.apps.retrieval`: distinctiveness-guided shape retrieval (h vs g vs D2).
- :mod:`distinct.apps.sampling`: distinctiveness-guided adaptive Poisson-disk sampling.
- :mod:`distinct.apps.views`: best views of a scene by mean visible distinctiveness, built on
  :mod:`~distinct.apps.patches` (d of a scene from patches), :mod:`~distinct.apps.cameras`,
  :mod:`~distinct.apps.raycast` (visibility), :mod:`~distinct.apps.view_scores` and
  :mod:`~distinct.apps.view_render`.
- :mod:`distinct.apps.scenes`: a small synthetic scene builder for the views demo.
- :mod:`distinct.apps.io`: shape inputs and outputs shared by the applications.
"""
