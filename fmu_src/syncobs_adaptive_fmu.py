"""AdaptiveSyncObserver FMU: the synchronization observer that adapts its model parameters from the
pre-impact gaps (docs/design.md §11; inputs F, chi; outputs q, u, g, g_pre, impacts, theta, theta_std, sigma_g)."""

from syncobs.fmi.slave import SyncobsSlave as Fmi2Slave


class AdaptiveSyncObserver(Fmi2Slave):
    model_name = "AdaptiveSyncObserver"
