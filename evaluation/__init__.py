"""The evaluation layer: our method against the baselines, the paper's results.

Imports toolkit only (see tests/test_architecture.py). Modules, from the
bottom up:

* :mod:`evaluation.baselines`: the per-frame spatial Laplacian, any editor through the edit rules;
* :mod:`evaluation.warping`: motion warping (IK layers blended in time);
* :mod:`evaluation.measures`: the metrics of one edited clip;
* :mod:`evaluation.methods`: every method on one edit, the baselines' tuning;
* :mod:`evaluation.plots`: the figures (matplotlib, extra ``eval``);
* :mod:`evaluation.compare`: ``motionlap compare`` (tables, summary.json, details.json);
* :mod:`evaluation.paper`: the paper's experiments (the edits, Table 1, alpha/beta);
* :mod:`evaluation.results`: results.md and the claims checked;
* :mod:`evaluation.evaluate`: ``motionlap evaluate``, all of it in one run;
* :mod:`evaluation.progress`: progress lines on stderr;
* :mod:`evaluation.cli`, :mod:`evaluation.bench`: the commands and the bench section.
"""
