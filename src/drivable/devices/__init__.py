"""Devices (optional extra ``drivable[devices]``, pyserial): the Hokuyo URG-04LX over SCIP
2.0 (:mod:`.scip`), the servo controllers (:mod:`.servo`), directed scans and levelling
(:mod:`.directed`) and recording into sweeps (:mod:`.record`). The drivers import neither the
simulator nor the calibration fitter; the simulated laser and board that stand in for these
devices are in :mod:`drivable.sim`."""
