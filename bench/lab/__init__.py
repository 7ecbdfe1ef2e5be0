"""The two-host lab: two network namespaces joined by a veth pair (:mod:`bench.lab.netns`), cosim run
across them (:mod:`bench.lab.across`) and a delaying TCP relay where the kernel has no netem
(``bench/lab/relay.py``). Used by ``bench/bench_network.py`` and the deployment tests
(``tests/deploy``)."""
