"""The league's protocols, in and out: SSL-Vision and the game controller's referee received over
UDP (`vision`, `referee`, on `udp`'s sockets), and the simulators driven over the simulation
protocol and grSim's legacy packet (`simulator`). Message classes are `host_ai.ssl.proto`'s.

Production code: a real field and a simulated one use the same receivers and clients.
"""
