"""The architectures ``diag pretrain`` trains, by name: one list for the command line's choices
and the experiments' checks. Kept free of torch so that checking a name imports none; the
classes themselves are ``diag.core.models.MODELS``."""

TRAINABLE = ("propnet", "paper_cnn", "streamnet")
