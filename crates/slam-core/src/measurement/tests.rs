#![allow(clippy::unwrap_used)]
use super::*;

/// The closed-form range and bearing equal `|q|` and `atan2(q_y, q_x)` of
/// `q = (x * sensor_offset)^-1 l` built from the pose operations, for sensors at the
/// origin, shifted, and shifted and rotated.
#[test]
fn the_closed_form_is_the_composed_transform() {
    let offsets = [
        Pose2::identity(),
        Pose2::new(3.78, 0.5, 0.0),
        Pose2::new(-0.2, 0.1, 1.2),
    ];
    let poses = [
        Pose2::new(0.0, 0.0, 0.0),
        Pose2::new(1.5, -2.0, 2.9),
        Pose2::new(-7.0, 3.0, -1.1),
    ];
    let landmark = Point2::new(4.0, 1.0);
    for offset in offsets {
        let model = RangeBearing::with_offset(0.1, 0.01, offset).unwrap();
        for pose in &poses {
            let q = pose.compose(&offset).transform_to(&landmark);
            let z = model.linearize(pose, &landmark).unwrap().z;
            assert!((z[0] - q.coords.norm()).abs() < 1e-12, "{offset:?} {pose:?}");
            assert!(wrap_angle(z[1] - q.y.atan2(q.x)).abs() < 1e-12, "{offset:?} {pose:?}");
        }
    }
}

/// `linearize_each` gives what one `linearize` call per landmark gives, bit for bit and
/// error for error (a landmark at the sensor, a non-finite one), for every model,
/// through the enum too.
#[test]
fn linearizing_many_landmarks_at_once_is_linearizing_each() {
    let models = [
        MeasurementModelKind::RangeBearing(RangeBearing::new(0.1, 0.01).unwrap()),
        MeasurementModelKind::RangeBearing(RangeBearing::with_offset(0.1, 0.01, Pose2::new(3.78, 0.5, 0.3)).unwrap()),
        MeasurementModelKind::WorldOffset(WorldOffset::new(0.1, 0.2).unwrap()),
        MeasurementModelKind::RobotFrameOffset(RobotFrameOffset::new(0.1, 0.2).unwrap()),
    ];
    let pose = Pose2::new(1.5, -2.0, 2.9);
    for model in &models {
        let sensor = match model {
            MeasurementModelKind::RangeBearing(m) => pose.compose(&m.sensor_offset).position(),
            _ => pose.position(),
        };
        let landmarks = [
            Point2::new(4.0, 1.0),
            sensor,
            Point2::new(f64::NAN, 0.0),
            Point2::new(-3.0, 7.5),
        ];
        let mut many = Vec::new();
        model.linearize_each(&pose, &landmarks, &mut many);
        assert_eq!(many.len(), landmarks.len());
        for (l, got) in landmarks.iter().zip(&many) {
            fn bits(r: &Result<MeasurementLinearization>) -> std::result::Result<Vec<u64>, String> {
                r.as_ref().map_err(ToString::to_string).map(|m| {
                    let mut v: Vec<u64> = m.z.iter().map(|x| x.to_bits()).collect();
                    v.extend(m.jac_pose.iter().chain(m.jac_landmark.iter()).map(|x| x.to_bits()));
                    v
                })
            }
            let one = model.linearize(&pose, l);
            match (bits(&one), bits(got)) {
                (Ok(a), Ok(b)) => assert_eq!(a, b, "{model:?} at {l:?}"),
                (Err(a), Err(b)) => assert_eq!(a, b),
                (a, b) => panic!("{model:?} at {l:?}: {:?} against {:?}", a.is_ok(), b.is_ok()),
            }
        }
    }
}

/// A landmark is in view between the smallest and largest range and within the
/// half-angle, in the sensor's frame; bad limits are refused by name.
#[test]
fn a_field_of_view_holds_what_lies_between_its_ranges_and_within_its_angle() {
    let model = RangeBearing::new(0.1, 0.01).unwrap();
    let view = FieldOfView {
        min_range: 1.0,
        max_range: 4.0,
        half_angle: 0.45,
    };
    let pose = Pose2::new(1.0, 1.0, 0.0);
    let at = |range: f64, bearing: f64| Point2::new(1.0 + range * bearing.cos(), 1.0 + range * bearing.sin());
    assert!(view.contains(&model, &pose, &at(2.0, 0.0)));
    assert!(view.contains(&model, &pose, &at(1.0, 0.44)));
    assert!(view.contains(&model, &pose, &at(4.0, -0.44)));
    assert!(!view.contains(&model, &pose, &at(0.99, 0.0)));
    assert!(!view.contains(&model, &pose, &at(4.01, 0.0)));
    assert!(!view.contains(&model, &pose, &at(2.0, 0.46)));
    view.validate().unwrap();
    for (bad, name) in [
        (FieldOfView { min_range: 4.0, ..view }, "min_range"),
        (
            FieldOfView {
                min_range: -0.5,
                ..view
            },
            "min_range",
        ),
        (FieldOfView { max_range: 0.0, ..view }, "max_range"),
        (
            FieldOfView {
                half_angle: 4.0,
                ..view
            },
            "half_angle",
        ),
    ] {
        let error = bad.validate().unwrap_err().to_string();
        assert!(error.contains(name), "{error}");
    }
}
