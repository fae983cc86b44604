"""The pythonfmu FMU scripts, one per FMU; installed as ``syncobs.fmu_src`` (see syncobs.shipped)."""
