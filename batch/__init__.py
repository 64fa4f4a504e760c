"""The batch layer: a whole mocap library at once, on a Dask cluster (local by default).

Every job is a call of the function the single command runs
(:func:`motionlap.toolkit.commands.edit_files`,
:func:`motionlap.skinning.files.retarget_files`, :func:`motionlap.skinning.files.skin`,
:func:`motionlap.viewer.render.render_file`). Imports toolkit, skinning and viewer (the
last two only inside the jobs that need them), and Dask's ``distributed`` (extra
``[batch]``).

* :mod:`motionlap.batch.jobs`: what a job is, its content hash, running one (on a worker);
* :mod:`motionlap.batch.runner`: the cluster, submission, retries, resuming, the summary;
* :mod:`motionlap.batch.cli`: ``motionlap batch``; :mod:`motionlap.batch.bench`:
  ``motionlap bench --batch``.
"""
