"""The shipped scenarios and sweeps (TOML); installed as ``syncobs.scenarios`` (see syncobs.shipped)."""
