"""The batch layer: a whole mocap library at once, on a Dask cluster (local by default).

Every job is a call of the function the single command runs
(:func:`toolkit.commands.edit_files`, :func:`skinning.cli.retarget_files`,
:func:`skinning.cli.skin`, :func:`viewer.cli.render_file`). Imports toolkit,
skinning and viewer (the last two only inside the jobs that need them), and
Dask's ``distributed`` (extra ``[batch]``).

* :mod:`batch.jobs`: what a job is, its content hash, running one (on a worker);
* :mod:`batch.runner`: the cluster, submission, retries, resuming, the summary;
* :mod:`batch.cli`: ``motionlap batch``; :mod:`batch.bench`: ``motionlap bench --batch``.
"""
