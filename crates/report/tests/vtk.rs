use magevo_report::vtk::*;

#[test]
fn vtk_series_round_trip() {
    for enc in [VtkEncoding::Base64, VtkEncoding::Ascii] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("vtk");
        let mut s = VtkSeries::create(&out, "particles")
            .unwrap()
            .with_encoding(enc);
        assert!(
            read_pvd(&s.pvd_path()).unwrap().is_empty(),
            "empty series still opens"
        );
        let times = [0.0, 0.0125, 0.025];
        let mut paths = Vec::new();
        for (k, &t) in times.iter().enumerate() {
            let n = 50 + k;
            let pos: Vec<[f32; 3]> = (0..n)
                .map(|i| [i as f32 * 0.1, 1.5 + k as f32, -0.25])
                .collect();
            let seg: Vec<i32> = (0..n).map(|i| (i % 9) as i32).collect();
            let j: Vec<f32> = (0..n).map(|i| 1.0 + i as f32 * 1e-3).collect();
            let v: Vec<[f32; 3]> = (0..n).map(|i| [0.0, i as f32, -(i as f32)]).collect();
            let arrays = [
                PointArray::Int {
                    name: "segment",
                    values: &seg,
                },
                PointArray::Scalar {
                    name: "J",
                    values: &j,
                },
                PointArray::Vector {
                    name: "velocity_mm_s",
                    values: &v,
                },
            ];
            let p = s.write_frame(t, &pos, &arrays).unwrap();
            // The .pvd is valid after every frame.
            assert_eq!(read_pvd(&s.pvd_path()).unwrap().len(), k + 1);
            paths.push(p);
        }
        // Length mismatch is rejected.
        let pos = vec![[0.0f32; 3]; 3];
        let bad = [PointArray::Scalar {
            name: "x",
            values: &[1.0],
        }];
        assert!(s.write_frame(1.0, &pos, &bad).is_err());
        let pvd = s.finish().unwrap();
        assert_eq!(pvd, out.join("particles.pvd"));
        let listed = read_pvd(&pvd).unwrap();
        assert_eq!(listed.len(), 3);
        for (k, (t, f)) in listed.iter().enumerate() {
            assert_eq!(*t, times[k]);
            assert_eq!(f, &format!("particles_{k:06}.vtu"));
            assert_eq!(out.join(f), paths[k]);
        }
        let d = read_vtu(&paths[2]).unwrap();
        assert_eq!((d.points, d.cells), (52, 52));
        assert_eq!(d.time_s, Some(0.025));
        let names: Vec<&str> = d.arrays.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "position_mm",
                "connectivity",
                "offsets",
                "types",
                "segment",
                "J",
                "velocity_mm_s"
            ]
        );
        let pos = d.array("position_mm").unwrap();
        assert_eq!((pos.components, pos.values.len()), (3, 156));
        assert_eq!(&pos.values[3..6], &[0.1f32 as f64, 3.5, -0.25]);
        assert_eq!(d.array("types").unwrap().values, vec![1.0; 52]);
        assert_eq!(d.array("offsets").unwrap().values[51], 52.0);
        assert_eq!(d.array("segment").unwrap().values[10], 1.0);
        assert_eq!(d.array("J").unwrap().values[7], 1.007f32 as f64);
        let v = d.array("velocity_mm_s").unwrap();
        assert_eq!(v.components, 3);
        assert_eq!(&v.values[3 * 5..3 * 6], &[0.0, 5.0, -5.0]);
        let text = std::fs::read_to_string(&paths[0]).unwrap();
        assert!(text.contains("type=\"UnstructuredGrid\""));
        assert!(text.contains(if enc == VtkEncoding::Ascii {
            "format=\"ascii\""
        } else {
            "format=\"binary\""
        }));
        // Only .vtu and .pvd files: no temp files left.
        for e in std::fs::read_dir(&out).unwrap() {
            let n = e.unwrap().file_name().into_string().unwrap();
            assert!(n.ends_with(".vtu") || n.ends_with(".pvd"), "{n}");
        }
    }
}
