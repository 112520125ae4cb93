//! Bad input never panics: random byte streams into the framer and the emulated chain, random
//! instruction packets, random Fast Sync Read payloads, random MIT frames.

use firmware_bridge::can::mit::{self, MitCommand, MitRanges};
use firmware_bridge::dynamixel::fast_sync_read::{parse_fast_sync, ReadSlot};
use firmware_bridge::dynamixel::protocol::{encode_instruction, Framer};
use firmware_bridge::emulator::{Chain, ChainOptions};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_into_the_chain(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..300), 0..8)) {
        let mut chain = Chain::new(ChainOptions { ids: vec![1, 2, 3], ..Default::default() });
        let mut f = Framer::new(1024);
        let mut out = Vec::new();
        for c in &chunks {
            f.push(c);
            while let Some(fr) = f.next_frame() {
                chain.handle_frame(fr, &mut out);
            }
        }
    }

    #[test]
    fn random_instructions_into_the_chain(
        packets in prop::collection::vec((prop_oneof![Just(0xFEu8), 0u8..5], any::<u8>(), prop::collection::vec(any::<u8>(), 0..40)), 1..20)
    ) {
        let mut chain = Chain::new(ChainOptions { ids: vec![1, 2, 3, 4], ..Default::default() });
        let mut f = Framer::new(4096);
        let mut out = Vec::new();
        for (id, inst, params) in &packets {
            let mut pkt = Vec::new();
            encode_instruction(&mut pkt, *id, *inst, params);
            f.push(&pkt);
            while let Some(fr) = f.next_frame() {
                chain.handle_frame(fr, &mut out);
            }
            chain.advance(0.001);
        }
        // Whatever was answered must itself frame cleanly.
        let mut g = Framer::new(1 << 16);
        g.push(&out);
        while g.next_frame().is_some() {}
    }

    #[test]
    fn random_fast_sync_payloads(p in prop::collection::vec(any::<u8>(), 0..600), len in 0u16..40) {
        let mut slots: Vec<ReadSlot> = (1..=20).map(ReadSlot::new).collect();
        let s = parse_fast_sync(&p, len, &mut slots);
        prop_assert!(s.answered <= 20);
        prop_assert_eq!(slots.iter().filter(|x| x.seen).count(), s.answered);
    }

    #[test]
    fn random_mit_frames(d in prop::collection::vec(any::<u8>(), 0..9), p in any::<f64>(), v in any::<f64>(), t in any::<f64>()) {
        let r = MitRanges::AK80_6;
        let _ = mit::decode_reply(&d, &r);
        let c = mit::decode_command(&mit::encode_command(&MitCommand { p, v, kp: t, kd: t, t_ff: t }, &r), &r);
        prop_assert!(c.p >= r.p_min && c.p <= r.p_max);
        prop_assert!(c.v >= r.v_min && c.v <= r.v_max);
        prop_assert!(c.t_ff >= r.t_min && c.t_ff <= r.t_max);
    }
}
