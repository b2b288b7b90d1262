use super::*;
use PixelFormat::{Gray, Mjpeg, Nv12, Yuyv};

/// The default `source.formats`.
fn default_formats() -> Vec<PixelFormat> {
    vec![
        Gray,
        Nv12,
        PixelFormat::Yuv420p,
        PixelFormat::Yvu420p,
        Yuyv,
        PixelFormat::Uyvy,
        Mjpeg,
    ]
}

fn want() -> Want {
    Want {
        track_width: 320,
        fps: 30,
        size: None,
        formats: default_formats(),
        formats_configured: false,
    }
}

fn code(f: PixelFormat) -> &'static str {
    match f {
        Gray => "GREY",
        Nv12 => "NV12",
        Yuyv => "YUYV",
        Mjpeg => "MJPG",
        _ => "YU12",
    }
}

/// A format with discrete sizes, each at the listed rates.
fn discrete(f: PixelFormat, sizes: &[(u32, u32, &[f64])]) -> FormatReport {
    FormatReport {
        fourcc: code(f).into(),
        description: String::new(),
        format: Some(f),
        sizes: sizes
            .iter()
            .map(|(w, h, r)| SizeReport {
                size: FrameSizes::Discrete {
                    width: *w,
                    height: *h,
                },
                rates: Rates::Listed(r.to_vec()),
            })
            .collect(),
    }
}

/// What a typical UVC webcam offers: YUYV up to 1280x720 (slow above 640x480), MJPEG to 1080p.
fn webcam() -> Vec<FormatReport> {
    vec![
        discrete(
            Yuyv,
            &[
                (640, 480, &[30.0, 15.0]),
                (320, 240, &[30.0, 15.0]),
                (160, 120, &[30.0]),
                (1280, 720, &[10.0, 7.5]),
            ],
        ),
        discrete(
            Mjpeg,
            &[
                (1920, 1080, &[30.0]),
                (1280, 720, &[30.0]),
                (640, 480, &[30.0]),
                (320, 240, &[30.0]),
            ],
        ),
    ]
}

fn pick(formats: &[FormatReport], w: &Want) -> Pick {
    choose(formats, w).expect("a pick")
}

/// `p`'s reason says `part` (the whole reason in the failure).
#[track_caller]
fn assert_reason(p: &Pick, part: &str) {
    assert!(
        p.reason.contains(part),
        "reason {:?} lacks {part:?}",
        p.reason
    );
}

#[test]
fn the_smallest_raw_mode_wide_enough_and_fast_enough_is_picked() {
    let p = pick(&webcam(), &want());
    assert_eq!(
        (p.format, p.width, p.height, p.fps),
        (Yuyv, 320, 240, Some(30.0))
    );
    assert_eq!(p.summary(), "YUYV 320x240 @ 30 fps");
    assert_eq!(p.reason, "smallest raw mode ≥ 320 px wide reaching 30 fps");
    assert_eq!(
        p.skipped,
        ["MJPG 320x240 @ 30 fps skipped: MJPEG (decoded) after a raw format at equal size"]
    );
}

#[test]
fn a_larger_tracking_width_picks_a_larger_mode() {
    let w = Want {
        track_width: 640,
        ..want()
    };
    let p = pick(&webcam(), &w);
    assert_eq!((p.format, p.width, p.height), (Yuyv, 640, 480));
    let w = Want {
        track_width: 1000,
        ..want()
    };
    // YUYV 1280x720 reaches 10 fps only: MJPEG at the same size does 30.
    let p = pick(&webcam(), &w);
    assert_eq!((p.format, p.width, p.height), (Mjpeg, 1280, 720));
    assert_reason(&p, "no raw mode as small reaches it");
    assert_eq!(
        p.skipped,
        ["YUYV 1280x720 @ 10 fps skipped: 10 fps at most, below 30"]
    );
}

#[test]
fn a_higher_rate_than_any_mode_gives_the_fastest_wide_enough() {
    let w = Want { fps: 60, ..want() };
    let p = pick(&webcam(), &w);
    // All at most 30: the fastest (30), then the smallest, then raw before MJPEG.
    assert_eq!(
        (p.format, p.width, p.height, p.fps),
        (Yuyv, 320, 240, Some(30.0))
    );
    assert_reason(&p, "no mode ≥ 320 px wide reaches 60 fps");
}

#[test]
fn only_mjpeg_picks_the_smallest_mjpeg_mode() {
    let formats = vec![webcam().remove(1)];
    let p = pick(&formats, &want());
    assert_eq!((p.format, p.width, p.height), (Mjpeg, 320, 240));
    assert!(p.skipped.is_empty());
}

#[test]
fn only_large_sizes_gives_the_smallest_of_them() {
    let formats = vec![
        discrete(Mjpeg, &[(1920, 1080, &[30.0]), (1280, 720, &[30.0])]),
        discrete(Yuyv, &[(1920, 1080, &[5.0]), (1280, 720, &[10.0])]),
    ];
    let p = pick(&formats, &want());
    assert_eq!(p.summary(), "MJPG 1280x720 @ 30 fps");
    assert_eq!(
        p.skipped,
        ["YUYV 1280x720 @ 10 fps skipped: 10 fps at most, below 30"]
    );
}

#[test]
fn only_small_sizes_gives_the_largest_reaching_the_rate() {
    let formats = vec![discrete(
        Gray,
        &[
            (160, 120, &[30.0]),
            (176, 144, &[30.0]),
            (240, 180, &[15.0]),
        ],
    )];
    let p = pick(&formats, &want());
    assert_eq!((p.width, p.height), (176, 144));
    assert_eq!(
        p.reason,
        "no mode is 320 px wide: the largest reaching 30 fps"
    );
}

#[test]
fn wide_enough_but_slow_wins_over_fast_but_narrow() {
    let formats = vec![discrete(Yuyv, &[(160, 120, &[30.0]), (640, 480, &[15.0])])];
    let p = pick(&formats, &want());
    assert_eq!((p.width, p.height, p.fps), (640, 480, Some(15.0)));
}

#[test]
fn a_larger_mode_of_a_format_is_skipped_as_larger_than_needed() {
    let formats = vec![
        discrete(Gray, &[(320, 240, &[30.0])]),
        discrete(Mjpeg, &[(1920, 1080, &[30.0])]),
    ];
    let p = pick(&formats, &want());
    assert_eq!(
        p.skipped,
        ["MJPG 1920x1080 @ 30 fps skipped: larger than needed"]
    );
}

#[test]
fn among_raw_formats_at_equal_size_the_order_of_source_formats_decides() {
    let formats = vec![
        discrete(Yuyv, &[(320, 240, &[30.0])]),
        discrete(Nv12, &[(320, 240, &[30.0])]),
        discrete(Gray, &[(320, 240, &[30.0])]),
    ];
    let p = pick(&formats, &want());
    assert_eq!(p.format, Gray);
    assert_eq!(
        p.skipped,
        [
            "NV12 320x240 @ 30 fps skipped: after GREY in source.formats",
            "YUYV 320x240 @ 30 fps skipped: after GREY in source.formats"
        ]
    );
}

#[test]
fn a_smaller_area_wins_over_the_aspect_ratio() {
    // vivid's webcam sizes: 16:9 320x180 is smaller than 4:3 320x240.
    let formats = vec![discrete(
        Gray,
        &[
            (640, 480, &[30.0]),
            (320, 240, &[30.0]),
            (320, 180, &[30.0]),
        ],
    )];
    assert_eq!(pick(&formats, &want()).summary(), "GREY 320x180 @ 30 fps");
}

#[test]
fn near_rates_reach_the_wanted_one() {
    let formats = vec![discrete(Yuyv, &[(320, 240, &[29.97]), (640, 480, &[30.0])])];
    let p = pick(&formats, &want());
    assert_eq!((p.width, p.fps), (320, Some(30.0)));
}

#[test]
fn stepwise_sizes_give_the_tracking_width_at_the_largest_aspect_ratio() {
    let formats = vec![FormatReport {
        fourcc: "YUYV".into(),
        description: String::new(),
        format: Some(Yuyv),
        sizes: vec![SizeReport {
            size: FrameSizes::Range {
                min: (48, 32),
                max: (1920, 1080),
                step: (16, 8),
            },
            rates: Rates::Range {
                min: 1.0,
                max: 60.0,
            },
        }],
    }];
    let p = pick(&formats, &want());
    // 48 + 17 * 16 = 320; 320 * 1080 / 1920 = 180, on the 8-step from 32.
    assert_eq!((p.width, p.height, p.fps), (320, 184, Some(30.0)));
    let w = Want {
        track_width: 4000,
        ..want()
    };
    let p = pick(&formats, &w);
    assert_eq!((p.width, p.height), (1920, 1080));
}

#[test]
fn continuous_sizes_take_the_tracking_width_exactly() {
    let formats = vec![FormatReport {
        fourcc: "GREY".into(),
        description: String::new(),
        format: Some(Gray),
        sizes: vec![SizeReport {
            size: FrameSizes::Range {
                min: (16, 16),
                max: (4096, 3072),
                step: (1, 1),
            },
            rates: Rates::Unknown,
        }],
    }];
    let p = pick(&formats, &want());
    assert_eq!((p.width, p.height, p.fps), (320, 240, None));
    assert_eq!(p.summary(), "GREY 320x240");
    assert_reason(&p, "reports no frame rates");
}

#[test]
fn known_rates_win_over_unknown_ones_then_size() {
    let mut formats = vec![discrete(Yuyv, &[(640, 480, &[30.0])])];
    formats.push(FormatReport {
        sizes: vec![SizeReport {
            size: FrameSizes::Discrete {
                width: 320,
                height: 240,
            },
            rates: Rates::Unknown,
        }],
        ..discrete(Gray, &[])
    });
    let p = pick(&formats, &want());
    assert_eq!(p.summary(), "YUYV 640x480 @ 30 fps");
    assert_eq!(
        p.skipped,
        ["GREY 320x240 skipped: the driver reports no frame rates for it"]
    );
}

#[test]
fn no_interval_info_at_all_still_picks_by_size() {
    let formats = vec![FormatReport {
        sizes: [(640, 480), (320, 240), (160, 120)]
            .iter()
            .map(|&(width, height)| SizeReport {
                size: FrameSizes::Discrete { width, height },
                rates: Rates::Listed(Vec::new()),
            })
            .collect(),
        ..discrete(Yuyv, &[])
    }];
    let p = pick(&formats, &want());
    assert_eq!((p.width, p.height, p.fps), (320, 240, None));
}

#[test]
fn no_sizes_listed_asks_for_the_tracking_width() {
    let formats = vec![discrete(Mjpeg, &[]), discrete(Yuyv, &[])];
    let p = pick(&formats, &want());
    assert_eq!((p.format, p.width, p.height), (Yuyv, 320, 240));
    assert_reason(&p, "lists no frame sizes");
}

#[test]
fn a_configured_size_wins() {
    let w = Want {
        size: Some((1280, 720)),
        ..want()
    };
    // Offered by both: the one reaching the rate (YUYV does 10 fps at this size).
    let p = pick(&webcam(), &w);
    assert_eq!(
        (p.format, p.width, p.height, p.fps),
        (Mjpeg, 1280, 720, Some(30.0))
    );
    assert_reason(&p, "set to 1280x720");
    // Offered by MJPEG only.
    let w = Want {
        size: Some((1920, 1080)),
        ..want()
    };
    assert_eq!(pick(&webcam(), &w).summary(), "MJPG 1920x1080 @ 30 fps");
    // Offered by none: the first format, asked for it as it is.
    let w = Want {
        size: Some((800, 600)),
        ..want()
    };
    let p = pick(&webcam(), &w);
    assert_eq!((p.format, p.width, p.height, p.fps), (Yuyv, 800, 600, None));
    assert_reason(&p, "driver grants the nearest");
}

#[test]
fn a_configured_size_within_a_range_is_rounded_to_its_steps() {
    let formats = vec![FormatReport {
        sizes: vec![SizeReport {
            size: FrameSizes::Range {
                min: (16, 16),
                max: (1280, 720),
                step: (8, 8),
            },
            rates: Rates::Unknown,
        }],
        ..discrete(Gray, &[])
    }];
    let w = Want {
        size: Some((333, 250)),
        ..want()
    };
    let p = pick(&formats, &w);
    assert_eq!((p.width, p.height), (333, 250));
    assert_reason(&p, "does not list");
    let w = Want {
        size: Some((336, 248)),
        ..want()
    };
    assert_reason(&pick(&formats, &w), "offered as it is");
}

#[test]
fn configured_formats_are_taken_in_their_order() {
    let w = Want {
        formats: vec![Mjpeg, Yuyv],
        formats_configured: true,
        ..want()
    };
    let p = pick(&webcam(), &w);
    assert_eq!(p.summary(), "MJPG 320x240 @ 30 fps");
    assert!(
        p.reason
            .starts_with("MJPG is the first of source.formats offered"),
        "{}",
        p.reason
    );
    assert_eq!(
        p.skipped,
        ["YUYV 320x240 @ 30 fps skipped: later in source.formats"]
    );
    // A format the list leaves out is never used.
    let w = Want {
        formats: vec![Mjpeg],
        formats_configured: true,
        track_width: 1000,
        ..want()
    };
    assert_eq!(pick(&webcam(), &w).format, Mjpeg);
    let w = Want {
        formats: vec![Gray],
        formats_configured: true,
        ..want()
    };
    assert_eq!(choose(&webcam(), &w), None);
}

#[test]
fn unreadable_formats_are_ignored() {
    let mut formats = webcam();
    formats.insert(
        0,
        FormatReport {
            fourcc: "H264".into(),
            description: String::new(),
            format: None,
            sizes: vec![SizeReport {
                size: FrameSizes::Discrete {
                    width: 320,
                    height: 240,
                },
                rates: Rates::Listed(vec![30.0]),
            }],
        },
    );
    assert_eq!(pick(&formats, &want()).format, Yuyv);
    assert_eq!(choose(&formats[..1], &want()), None);
    assert_eq!(choose(&[], &want()), None);
    // Also with a configured size: nothing usable is nothing to ask for.
    let sized = Want {
        size: Some((320, 240)),
        ..want()
    };
    assert_eq!(choose(&formats[..1], &sized), None);
    assert_eq!(choose(&[], &sized), None);
}

#[test]
fn tracking_at_full_size_wants_640() {
    let w = Want {
        track_width: 0,
        ..want()
    };
    assert_eq!(pick(&webcam(), &w).summary(), "YUYV 640x480 @ 30 fps");
}

#[test]
fn ties_are_broken_the_same_way_whatever_the_listing_order() {
    let mut formats = vec![
        discrete(Mjpeg, &[(320, 240, &[30.0]), (320, 240, &[60.0])]),
        discrete(Yuyv, &[(240, 320, &[30.0]), (320, 240, &[30.0])]),
    ];
    let a = pick(&formats, &want());
    formats.reverse();
    for f in &mut formats {
        f.sizes.reverse();
    }
    let b = pick(&formats, &want());
    assert_eq!(a.summary(), b.summary());
    assert_eq!(a.format, Yuyv);
    assert_eq!((a.width, a.height), (320, 240));
}

#[test]
fn rates_are_written_short() {
    assert_eq!(rate_text(30.0), "30");
    assert_eq!(rate_text(29.97), "29.97");
    assert_eq!(rate_text(7.5), "7.5");
    assert_eq!(mode_text("GREY", 320, 180, None), "GREY 320x180");
}

fn unusable(fourcc: &str, description: &str) -> FormatReport {
    FormatReport {
        fourcc: fourcc.into(),
        description: description.into(),
        format: None,
        sizes: Vec::new(),
    }
}

#[test]
fn a_node_with_only_bayer_formats_is_told_apart() {
    // The kernel's names: a raw sensor (UVC-less phones, Raspberry Pi), an IPU3 CIO2 node.
    let sensor = [
        unusable("RGGB", "8-bit Bayer RGRG/GBGB"),
        unusable("pRAA", "10-bit Bayer RGRG/GBGB Packed"),
        unusable("RG10", "10-bit Bayer RGRG/GBGB"),
    ];
    assert!(bayer_only(&sensor));
    let ipu3 = [unusable("ip3b", "10-bit bayer BGGR IPU3 Packed")];
    assert!(bayer_only(&ipu3));
    // Bayer beside a format camscroll reads: that one is used, no Bayer error.
    let mut mixed = sensor.to_vec();
    mixed.push(discrete(Yuyv, &[(320, 240, &[30.0])]));
    assert!(!bayer_only(&mixed));
    assert!(choose(&mixed, &want()).is_some());
    // Neither Bayer nor readable (a compressed stream): the plain "no usable format".
    let h264 = [unusable("H264", "H.264")];
    assert!(!bayer_only(&h264));
    // RGB and grey codes are not mistaken for Bayer.
    for (code, d) in [("BGR3", "24-bit BGR 8-8-8"), ("GREY", "8-bit Greyscale")] {
        assert!(!is_bayer(&unusable(code, d)), "{code}");
    }
    assert_eq!(fourccs(&sensor), "RGGB, pRAA, RG10");
}
