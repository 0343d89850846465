"""Devices (optional extra ``drivable[devices]``, pyserial): the Hokuyo URG-04LX over SCIP
2.0 (:mod:`.scip`) and a simulated one on a pseudo-terminal (:mod:`.sim_urg`), so that the
whole chain runs with no hardware."""
