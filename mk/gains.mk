# gains.mk: the committed gains header for each robot file, and its golden check.
