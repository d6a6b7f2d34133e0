"""One run over several network hosts (``tools/run_multihost.py``).

* :mod:`.plan`: which node runs on which host, the hosts' clock offsets and link faults;
* :mod:`.netns`: the hosts as network namespaces on one bridge, and entering one.
"""
