"""Hardware abstraction over CAN (python-can), ROS-free: the frame map as data
(:mod:`.profile`), its codec (:mod:`.codec`) and the host side of the cyclic
exchange with the joint (:mod:`.joint_bus`)."""
