//! The link over real loopback sockets.

use super::*;
use mavlink::dialects::common::MavType;
use std::time::Duration;

fn cfg(sysid: u8) -> LinkConfig {
    LinkConfig::loopback(sysid, 1)
}

fn heartbeat() -> MavMessage {
    crate::peer::heartbeat(MavType::MAV_TYPE_GCS)
}

#[tokio::test]
async fn answers_every_peer_not_just_the_last() {
    let mut server = Link::bind(cfg(1)).await.unwrap();
    let mut a = Link::bind(cfg(200)).await.unwrap();
    let mut b = Link::bind(cfg(201)).await.unwrap();
    let to = server.local_addr();
    // Two datagrams each: a peer of one datagram is sent no broadcast (the peer table's policy).
    for _ in 0..peers::YOUNG_AFTER_DATAGRAMS {
        a.send_to(to, &heartbeat());
        b.send_to(to, &heartbeat());
    }
    // One wake-up may drain several datagrams.
    let mut frames = 0;
    while frames < 4 {
        let got = tokio::time::timeout(Duration::from_secs(2), server.recv())
            .await
            .unwrap();
        frames += got.len();
    }
    assert_eq!(frames, 4);
    assert_eq!(server.peers().len(), 2);
    server.send(&heartbeat());
    for l in [&mut a, &mut b] {
        let got = tokio::time::timeout(Duration::from_secs(2), l.recv())
            .await
            .unwrap();
        assert_eq!(got[0].header.system_id, 1);
        assert!(matches!(got[0].message, MavMessage::HEARTBEAT(_)));
    }
}

#[tokio::test]
async fn a_source_of_one_datagram_is_greeted_once_alone_and_sent_no_broadcast() {
    let mut server = Link::bind(cfg(1)).await.unwrap();
    let mut gcs = Link::bind(cfg(255)).await.unwrap();
    let mut stranger = Link::bind(cfg(200)).await.unwrap();
    let to = server.local_addr();
    let wait = Duration::from_secs(2);
    for k in 0..3 {
        let l = if k < 2 { &mut gcs } else { &mut stranger };
        l.send_to(to, &heartbeat());
        tokio::time::timeout(wait, server.recv()).await.unwrap();
    }
    let mut greet = Vec::new();
    server.take_greetings(&mut greet);
    assert_eq!(greet, vec![gcs.local_addr(), stranger.local_addr()]);
    server.take_greetings(&mut greet);
    assert!(greet.is_empty(), "taken once");
    assert_eq!(server.stats().greetings, 2);
    server.send(&heartbeat());
    let got = tokio::time::timeout(wait, gcs.recv()).await.unwrap();
    assert!(matches!(got[0].message, MavMessage::HEARTBEAT(_)));
    let nothing = tokio::time::timeout(Duration::from_millis(200), stranger.recv()).await;
    assert!(nothing.is_err(), "the stranger was sent {nothing:?}");
    // An answer to it goes to everyone and to it: one frame each.
    server.send_and_to(stranger.local_addr(), &heartbeat());
    for l in [&mut gcs, &mut stranger] {
        let got = tokio::time::timeout(wait, l.recv()).await.unwrap();
        assert_eq!(got.len(), 1);
    }
}

#[tokio::test]
async fn a_batch_is_one_datagram_per_address_and_keeps_order() {
    let mut v = Link::bind(cfg(1)).await.unwrap();
    let raw = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let to = raw.local_addr().unwrap();
    v.config.remotes.push(to);
    v.set_batching(true);
    for _ in 0..3 {
        v.send(&heartbeat());
    }
    assert_eq!(v.stats().datagrams_out, 0, "queued until flush");
    v.flush();
    v.flush(); // nothing queued: nothing sent
    let mut buf = [0u8; 2048];
    let wait = Duration::from_secs(2);
    let (n, _) = tokio::time::timeout(wait, raw.recv_from(&mut buf))
        .await
        .unwrap()
        .unwrap();
    let seqs: Vec<u8> = crate::wire::scan_datagram(&buf[..n])
        .filter_map(|i| match i {
            Item::Frame(f) => Some(f.header.sequence),
            _ => None,
        })
        .collect();
    assert_eq!(seqs, [0, 1, 2], "three frames in one datagram, in order");
    // A direct send goes after what is queued, never before it.
    v.send(&heartbeat());
    v.send_to(to, &heartbeat());
    let mut order = Vec::new();
    for _ in 0..2 {
        tokio::time::timeout(wait, raw.recv_from(&mut buf))
            .await
            .unwrap()
            .unwrap();
        order.push(buf[4]); // the sequence byte of a MAVLink 2 frame
    }
    assert_eq!(order, [3, 4]);
    assert_eq!((v.stats().frames_out, v.stats().datagrams_out), (5, 3));
    // Past one MTU, a batch is split, each datagram within MAX_BATCH_BYTES.
    for _ in 0..200 {
        v.send(&heartbeat());
    }
    v.flush();
    let mut total = 0;
    while total < 200 {
        let (n, _) = tokio::time::timeout(wait, raw.recv_from(&mut buf))
            .await
            .unwrap()
            .unwrap();
        assert!(n <= MAX_BATCH_BYTES, "{n} bytes");
        total += crate::wire::scan_datagram(&buf[..n]).count();
    }
    assert_eq!(total, 200);
}

#[tokio::test]
async fn garbage_and_corrupted_frames_are_counted_not_fatal() {
    let mut link = Link::bind(cfg(1)).await.unwrap();
    let from: SocketAddr = "127.0.0.1:9".parse().unwrap();
    let now = Instant::now();
    assert!(link.decode(b"hello world", from, now).is_empty());
    let mut other = Link::bind(cfg(2)).await.unwrap();
    let mut frame = other.encode(&heartbeat());
    let ok = link.decode(&frame, from, now);
    assert_eq!(ok.len(), 1);
    let last = frame.len() - 3;
    frame[last] ^= 0x55; // corrupt the payload: CRC fails
    assert!(link.decode(&frame, from, now).is_empty());
    let s = link.stats();
    assert_eq!((s.datagrams_in, s.frames_in, s.bad_datagrams), (3, 1, 2));
    assert_eq!(link.peers().len(), 1, "only the valid frame made a peer");
    // Two frames in one datagram.
    let mut two = other.encode(&heartbeat());
    two.extend(other.encode(&heartbeat()));
    assert_eq!(link.decode(&two, from, now).len(), 2);
}

#[tokio::test]
async fn recv_survives_cancellation() {
    let mut server = Link::bind(cfg(1)).await.unwrap();
    let mut a = Link::bind(cfg(2)).await.unwrap();
    for _ in 0..3 {
        // A receive cancelled by a timeout must not lose the buffer.
        assert!(
            tokio::time::timeout(Duration::from_millis(5), server.recv())
                .await
                .is_err()
        );
    }
    a.send_to(server.local_addr(), &heartbeat());
    let got = tokio::time::timeout(Duration::from_secs(2), server.recv())
        .await
        .unwrap();
    assert_eq!(got.len(), 1);
}

#[tokio::test]
async fn peer_table_is_bounded() {
    let mut link = Link::bind(cfg(1)).await.unwrap();
    let mut other = Link::bind(cfg(2)).await.unwrap();
    let frame = other.encode(&heartbeat());
    let t0 = Instant::now();
    for port in 0..10u16 {
        let from: SocketAddr = format!("127.0.0.1:{}", 20000 + port).parse().unwrap();
        link.decode(&frame, from, t0 + Duration::from_millis(port as u64));
    }
    assert_eq!(link.peers().len(), 4);
    assert!(
        link.peers().iter().all(|p| p.addr.port() >= 20006),
        "oldest forgotten first"
    );
}

#[tokio::test]
async fn a_spray_of_newcomers_never_evicts_an_established_peer() {
    let mut link = Link::bind(cfg(1)).await.unwrap();
    let mut other = Link::bind(cfg(2)).await.unwrap();
    let frame = other.encode(&heartbeat());
    let gcs: SocketAddr = "127.0.0.1:14550".parse().unwrap();
    let t0 = Instant::now();
    for s in 0..4 {
        link.decode(&frame, gcs, t0 + Duration::from_secs(s));
    }
    let t = t0 + Duration::from_secs(3);
    assert!(link.peers()[0].is_established(t));
    for port in 0..20_000u32 {
        let from: SocketAddr = format!("127.0.0.{}:{}", 2 + port / 60_000, 1024 + port % 60_000)
            .parse()
            .unwrap();
        link.decode(&frame, from, t + Duration::from_micros(port as u64 * 50));
    }
    assert_eq!(link.peers().len(), 4, "bounded");
    assert!(
        link.peers().iter().any(|p| p.addr == gcs),
        "the established GCS stays"
    );
    // A table full of established peers refuses newcomers rather than evict one.
    let mut full = Link::bind(LinkConfig {
        max_peers: 1,
        ..cfg(1)
    })
    .await
    .unwrap();
    for s in 0..4 {
        full.decode(&frame, gcs, t0 + Duration::from_secs(s));
    }
    full.decode(&frame, "127.0.0.1:9999".parse().unwrap(), t);
    assert_eq!(full.peers()[0].addr, gcs);
    assert_eq!(full.stats().peers_refused, 1);
    // ... until it falls silent.
    full.decode(
        &frame,
        "127.0.0.1:9999".parse().unwrap(),
        t + LIVELY_WITHIN * 2,
    );
    assert_eq!(full.peers()[0].addr.port(), 9999);
}

#[tokio::test]
async fn undecodable_commands_are_queued_with_their_id_and_target() {
    let mut link = Link::bind(cfg(1)).await.unwrap();
    let mut raw = [0u8; 33];
    raw[28..30].copy_from_slice(&42424u16.to_le_bytes());
    raw[30] = 1;
    raw[31] = 1;
    let h = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let from: SocketAddr = "127.0.0.1:9".parse().unwrap();
    let got = link.decode(&crate::wire::encode_v2(h, 76, &raw), from, Instant::now());
    assert!(got.is_empty());
    let u = link.take_unknown_commands();
    assert_eq!(
        u,
        vec![UnknownCommand {
            from,
            sender: (255, 190),
            command: 42424,
            target: (1, 1)
        }]
    );
    assert!(link.take_unknown_commands().is_empty());
    assert_eq!(link.stats().bad_frames, 1);
}
