"""The team server's links to a real field: serial ports to the robots, SSL-Vision over UDP.

- :mod:`fieldlink.serial_transport`: a ``teamserver.client.Transport`` on a serial port
  (Bluetooth SPP, ``/dev/rfcomm0``), with reconnection after a dropped link.
- :mod:`fieldlink.ssl_vision`: SSL-Vision's wire messages (our own ``.proto``) to and from
  ``teamserver.vision.VisionFrame`` and the field's geometry, in SI units.
- :mod:`fieldlink.vision_udp`: the multicast receiver and publisher (224.5.23.2:10006).
- :mod:`fieldlink.clock`: the wall clock both ends keep time by, with a speed factor.
- :mod:`fieldlink.field_team`: one team's team server on that I/O, running a policy.
- :mod:`fieldlink.field_robot`: one robot on that I/O, for step-by-step tools (the PID tuner).
- :mod:`fieldlink.simulated_field`: simulated U-bots behind pseudo-terminals and a vision feed,
  so the field code runs against the simulator exactly as against hardware.

Needs the ``field`` extra (pyserial, protobuf): ``pip install -e ".[field]"``.
See docs/field.md.
"""
