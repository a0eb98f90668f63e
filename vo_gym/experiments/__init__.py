"""The paper reproductions, a wing on top of the evaluation wing.

- :mod:`vo_gym.experiments.seed`: the seed experiment, VO-MPC against VO on the
  S-curve (``make demo``, ``vo-gym experiment seed``);
- :mod:`vo_gym.experiments.highway`: Fiorini & Shiller's 1998 highway example
  (``vo-gym experiment highway``), with :mod:`vo_gym.experiments.manoeuvres`, the
  manoeuvre an episode's path makes;
- :mod:`vo_gym.experiments.crowdnav`: CrowdNav's benchmark, rule for rule
  (``vo-gym experiment crowdnav``);
- :mod:`vo_gym.experiments.forecast`: how well each obstacle forecaster predicts
  CrowdNav's people, ADE and FDE at 1, 2 and 3 s (``vo-gym experiment forecast``);
- :mod:`vo_gym.experiments.oracle`: the global search given the obstacles' true
  future, which tells avoidable failures from unavoidable ones (analysis only);
- :mod:`vo_gym.experiments.common`: what they share.

Each writes its numbers, figures and a JSON report into an output directory; nothing
here prints.
"""
