"""The evaluation layer: our method against the baselines, the paper's results.

Imports toolkit only (see tests/test_architecture.py). Modules, from the
bottom up:

* :mod:`motionlap.evaluation.baselines`: the per-frame spatial Laplacian, any editor
  through the edit rules;
* :mod:`motionlap.evaluation.warping`: motion warping (IK layers blended in time);
* :mod:`motionlap.evaluation.measures`: the metrics of one edited clip;
* :mod:`motionlap.evaluation.methods`: every method on one edit, the baselines' tuning;
* :mod:`motionlap.evaluation.plots`: the figures (matplotlib, extra ``eval``);
* :mod:`motionlap.evaluation.compare`: ``motionlap compare`` (tables, summary.json, details.json);
* :mod:`motionlap.evaluation.paper`: the paper's experiments (the edits, Table 1, alpha/beta);
* :mod:`motionlap.evaluation.results`: results.md and the claims checked;
* :mod:`motionlap.evaluation.evaluate`: ``motionlap evaluate``, all of it in one run;
* :mod:`motionlap.evaluation.progress`: progress lines on stderr;
* :mod:`motionlap.evaluation.cli`, :mod:`motionlap.evaluation.bench`: the commands and the
  bench section.
"""
