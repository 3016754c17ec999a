//! Diffusion tags from DICOM: the standard enhanced-MR sequence (object built in
//! memory) and the Siemens private tags of two real mosaic files (opt-in).

use dicom::core::value::{DataSetSequence, PrimitiveValue, Value};
use dicom::core::{DataElement, Length, Tag, VR};
use dicom::object::InMemDicomObject;
use pennate_io::dicom::{DiffusionTagSource, diffusion_of};

fn fd(tag: Tag, v: &[f64]) -> DataElement<InMemDicomObject> {
    DataElement::new(
        tag,
        VR::FD,
        PrimitiveValue::F64(v.iter().copied().collect()),
    )
}

fn seq(tag: Tag, items: Vec<InMemDicomObject>) -> DataElement<InMemDicomObject> {
    DataElement::new(
        tag,
        VR::SQ,
        Value::Sequence(DataSetSequence::new(items, Length::UNDEFINED)),
    )
}

fn frame(b: f64, g: [f64; 3]) -> InMemDicomObject {
    let dir = InMemDicomObject::from_element_iter([fd(Tag(0x0018, 0x9089), &g)]);
    let bm = InMemDicomObject::from_element_iter([
        fd(Tag(0x0018, 0x9602), &[b * g[0] * g[0]]),
        fd(Tag(0x0018, 0x9603), &[b * g[0] * g[1]]),
        fd(Tag(0x0018, 0x9604), &[b * g[0] * g[2]]),
        fd(Tag(0x0018, 0x9605), &[b * g[1] * g[1]]),
        fd(Tag(0x0018, 0x9606), &[b * g[1] * g[2]]),
        fd(Tag(0x0018, 0x9607), &[b * g[2] * g[2]]),
    ]);
    let diff = InMemDicomObject::from_element_iter([
        fd(Tag(0x0018, 0x9087), &[b]),
        DataElement::new(
            Tag(0x0018, 0x9075),
            VR::CS,
            PrimitiveValue::from("DIRECTIONAL"),
        ),
        seq(Tag(0x0018, 0x9076), vec![dir]),
        seq(Tag(0x0018, 0x9601), vec![bm]),
    ]);
    InMemDicomObject::from_element_iter([seq(Tag(0x0018, 0x9117), vec![diff])])
}

#[test]
fn enhanced_per_frame_diffusion_sequence() {
    let obj = InMemDicomObject::from_element_iter([seq(
        Tag(0x5200, 0x9230),
        vec![
            frame(0.0, [0.0, 0.0, 0.0]),
            frame(1000.0, [0.6, 0.8, 0.0]),
            frame(1000.0, [0.0, 0.0, 1.0]),
        ],
    )]);
    let d = diffusion_of(&obj);
    assert_eq!(d.len(), 3);
    assert_eq!(d[1].b_value, Some(1000.0));
    assert_eq!(d[1].direction, Some([0.6, 0.8, 0.0]));
    let bm = d[1].b_matrix.unwrap();
    assert!(
        (bm[0] - 360.0).abs() < 1e-9
            && (bm[1] - 480.0).abs() < 1e-9
            && (bm[3] - 640.0).abs() < 1e-9
    );
    assert_eq!(d[2].directionality.as_deref(), Some("DIRECTIONAL"));
    assert_eq!(d[0].source, DiffusionTagSource::Standard);
}

#[test]
fn non_dwi_objects_have_no_diffusion_entries() {
    let obj = InMemDicomObject::from_element_iter([DataElement::new(
        Tag(0x0010, 0x0010),
        VR::PN,
        PrimitiveValue::from("Anon"),
    )]);
    assert!(diffusion_of(&obj).is_empty());
}

#[cfg(feature = "shared-tests")]
#[test]
fn siemens_mosaics_b0_and_b1000() {
    use pennate_io::dicom::read_diffusion;
    let s = std::env::var_os("PENNATE_SHARED")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
        });
    let d = s.join("data/dti/dicom_siemens");
    assert!(d.exists(), "shared-tests: {} missing", d.display());
    let b0 = read_diffusion(&d.join("siemens_dwi_0.dcm.gz")).unwrap();
    assert_eq!(b0.len(), 1);
    assert_eq!(b0[0].source, DiffusionTagSource::SiemensPrivate);
    assert_eq!(b0[0].b_value, Some(0.0));
    assert_eq!(b0[0].direction, None);
    let b1 = read_diffusion(&d.join("siemens_dwi_1000.dcm.gz")).unwrap();
    assert_eq!(b1[0].b_value, Some(1000.0));
    let g = b1[0].direction.unwrap();
    for (a, b) in g.iter().zip([0.99997449, 0.00505012, -0.00505012]) {
        assert!((a - b).abs() < 1e-7, "direction {g:?}");
    }
    let bm = b1[0].b_matrix.unwrap();
    for (a, b) in bm.iter().zip([992.0, 5.0, -5.0, 1.0, -1.0, 1.0]) {
        assert!((a - b).abs() < 0.5, "b-matrix {bm:?}");
    }
    let e = read_diffusion(&d.join("../small_64D.bval"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("small_64D.bval"), "{e}");
}
