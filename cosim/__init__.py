"""Co-simulation of the rendezvous components: scenarios, the in-process reference
simulation, the fmpy master and the ``rendezvous`` command line."""
