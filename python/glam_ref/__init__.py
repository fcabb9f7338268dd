"""Python reference of the GLaM model as docs/glam-model.md specifies it."""
