"""Two vehicles side by side (instances 0 and 1): distinct system ids and ports; MAVSDK reaches
both; commands to one leave the other alone."""

import asyncio

from pymavlink import mavutil

from mavsdk_adapters import Native, wait_until


def test_two_instances_distinct_and_both_reachable(make_vehicle):
    a = make_vehicle(instance=0)
    b = make_vehicle(instance=1)
    assert a.port != b.port and a.client_port != b.client_port

    async def both():
        da, db = Native(), Native()
        await da.connect(a.client_port)
        await db.connect(b.client_port)
        try:
            assert await da.system_id() == 1
            assert await db.system_id() == 2
            await db.arm()
            await wait_until(lambda: _is(db.armed(), True), 5, "instance 1 armed")
            await asyncio.sleep(0.5)
            assert await da.armed() is False, "instance 0 untouched"
        finally:
            await da.close()
            await db.close()

    asyncio.run(asyncio.wait_for(both(), 60))

    # On the wire: each speaks as its own system.
    for v, sysid in ((a, 1), (b, 2)):
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{v.port}", source_system=250)
        m.mav.heartbeat_send(6, 8, 0, 0, 0)
        hb = m.wait_heartbeat(timeout=5)
        assert hb.get_srcSystem() == sysid
        m.close()


async def _is(value, expect):
    return (await value) is expect
