"""The salient-object models that ship with the package (see NOTICE)."""
