"""Design files shipped with pcm (``prototype.toml``: the paper's robot; load it with
:func:`pcm.load_design`)."""
